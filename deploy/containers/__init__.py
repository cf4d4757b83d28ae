"""``zswarm containers``: the images built with podman (:mod:`.podman`), the pod rendered from the compose file
(:mod:`.kube`) and the run's timeline (:mod:`.run`); docs/containers.md."""
