"""Running the swarm: ``zswarm launch`` (:mod:`.launcher`, built from the parts in :mod:`.parts`),
its child processes (:mod:`.processes`), the multi-host topology in network namespaces
(:mod:`.netns`); and the files to run agents per container or per robot: ``zenoh/*.json5``,
``Dockerfile``, ``docker-compose.yml``, ``systemd/`` (docs/deploy.md)."""
