"""Running the swarm, one job per sub-package: :mod:`.launch` (``zswarm launch``: its plan, its context-managed
parts, the child processes, CPU accounting, the network-namespace topology), :mod:`.hil` (``zswarm hil``: the
vcan hardware-in-the-loop run and its VM), :mod:`.containers` (``zswarm containers``: the images under podman,
the pod, the run's timeline), :mod:`.certs` (``zswarm certs``: a swarm's CA and identities); the Debian packages
the HIL VM and the images are built from (:mod:`.host_packages`). Judging what they produce is
:mod:`zswarm.analysis`'s. And the files to run agents per container or per robot: ``zenoh/*.json5``,
``Dockerfile``, ``docker-compose.yml``, ``zswarm-pod.yaml``, ``systemd/`` (docs/deploy.md)."""
