# One image for every role; the command picks it:
#   router:  zswarm router --zenoh-config /etc/zswarm/router.json5
#   world:   zswarm sim SCENARIO --zenoh-config /etc/zswarm/world.json5
#   agent:   zswarm agent --id I SCENARIO --zenoh-config /etc/zswarm/agent.json5
# Build from the repository root: docker build -f deploy/Dockerfile -t zswarm .
FROM python:3.11-slim
# which extras (pyproject.toml): "all" runs every role; a robot's agent needs none ("--build-arg EXTRAS=")
ARG EXTRAS=all
WORKDIR /opt/zswarm
COPY pyproject.toml README.md MANIFEST.in ./
COPY tools tools
COPY zswarm zswarm
COPY agent agent
COPY sim_bridge sim_bridge
COPY protocol protocol
COPY scenarios scenarios
COPY deploy deploy
RUN pip install --no-cache-dir ".${EXTRAS:+[$EXTRAS]}" && mkdir -p /etc/zswarm && cp deploy/zenoh/*.json5 /etc/zswarm/
# no CAN in a container without --network host and a SocketCAN device: agents and world share the
# loopback-only zswarm_udp bus only inside one network namespace, so compose runs them as one pod-like
# group on a shared network namespace (see docker-compose.yml)
ENTRYPOINT ["zswarm"]
CMD ["--help"]
