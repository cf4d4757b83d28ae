# One image per install: the agent's (the base install: agent, router, mission, certs; no pymunk, no
# matplotlib) and the full one (the world, the recorder, figures). The command picks the role:
#   router:  zswarm router --zenoh-config /etc/zswarm/router.json5 --zenoh-certs /certs ...
#   world:   zswarm sim SCENARIO --mission --zenoh-config /etc/zswarm/world.json5 --zenoh-certs /certs
#   agent:   zswarm agent --id I SCENARIO --zenoh-config /etc/zswarm/agent.json5 --zenoh-certs /certs
# Installs are pinned by file: WHEELS holds zswarm's wheel and every dependency's, nothing is fetched here.
# From the repository root (make containers does all of it with podman, on a base made from Debian's packages):
#   pip wheel --wheel-dir wheels '.[all]'
#   docker build -f deploy/Dockerfile --build-arg EXTRAS= -t zswarm-agent .
#   docker build -f deploy/Dockerfile --build-arg EXTRAS=all -t zswarm .
ARG BASE=python:3.11-slim
FROM ${BASE} AS install
ARG EXTRAS=all
ARG WHEELS=wheels
COPY ${WHEELS} /tmp/wheels
RUN python3 -m venv /opt/zswarm \
 && /opt/zswarm/bin/pip install --no-cache-dir --no-index --find-links /tmp/wheels "zswarm${EXTRAS:+[$EXTRAS]}"

# the image: the base and the installed environment, not the wheels it came from
FROM ${BASE}
COPY --from=install /opt/zswarm /opt/zswarm
RUN useradd --system --uid 10001 --user-group --home-dir /var/lib/zswarm --create-home zswarm
# the Zenoh configs are carried; certificates are mounted at /certs (read-only), never baked in
COPY deploy/zenoh /etc/zswarm
COPY deploy/zswarm-healthy /usr/local/bin/zswarm-healthy
ENV PATH=/opt/zswarm/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    ZSWARM_HEALTH_FILE=/tmp/zswarm-health
USER zswarm
WORKDIR /var/lib/zswarm
# healthy while the process's loop runs: an agent (or the world) rewrites ZSWARM_HEALTH_FILE with its
# diagnostics every second; paused or stopped (SIGSTOP), the file ages and the check fails
HEALTHCHECK --interval=2s --timeout=2s --start-period=30s --retries=2 CMD ["zswarm-healthy"]
ENTRYPOINT ["zswarm"]
CMD ["--help"]
