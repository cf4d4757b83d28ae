# zswarm as containers, one pod per swarm: the router, the mission, the world and one container per agent share
# the router's network namespace, as a Kubernetes pod's containers share localhost, so each robot's CAN bus
# between its agent and its emulated axes (zswarm_udp: loopback-only multicast, a group per robot) joins
# those containers and nothing else. On real robots each agent drives its own can0 (socketcan) instead.
# Secure: mutual TLS and the router's access control. The certificates are made at start by the one-shot
# `certs` service into a volume (never baked into an image) that every other service mounts read-only.
# The Zenoh configs are in the images (/etc/zswarm, from deploy/zenoh).
# deploy/zswarm-pod.yaml is generated from this file (python -m zswarm.deploy.containers.kube; a test keeps them equal).
# Build the images first (deploy/Dockerfile), then: docker compose -f deploy/docker-compose.yml up
name: zswarm
x-agent: &agent
  image: localhost/zswarm-agent:latest
  network_mode: "service:router"
  depends_on: [router]
  volumes: ["certs:/certs:ro"]
  restart: "no"
  stop_grace_period: 10s
  healthcheck: &health
    test: ["CMD", "zswarm-healthy"]
    interval: 2s
    timeout: 2s
    retries: 2
    start_period: 30s
volumes:
  certs: {}
  results: {}
networks:
  swarm: { internal: true }  # no route off the machine; to reach the router from its host, publish 7447 instead
services:
  certs:
    image: localhost/zswarm-agent:latest
    build: { context: .., dockerfile: deploy/Dockerfile, args: { EXTRAS: "" } }
    volumes: ["certs:/certs"]
    command: ["certs", "/certs", "--swarm", "default", "--robots", "4"]
    healthcheck: { disable: true }
    restart: "no"
  router:
    image: localhost/zswarm-agent:latest
    depends_on: { certs: { condition: service_completed_successfully } }
    volumes: ["certs:/certs:ro"]
    command: ["router", "--zenoh-config", "/etc/zswarm/router.json5", "--zenoh-certs", "/certs",
              "--swarm", "default", "--robots", "4"]
    networks: [swarm]
    healthcheck: { disable: true }
    restart: "no"
  mission:
    <<: *agent
    healthcheck: { disable: true }
    command: ["mission", "paper-unicycle", "--lead", "15", "--zenoh-config", "/etc/zswarm/world.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs"]
  world:
    <<: *agent
    image: localhost/zswarm:latest
    build: { context: .., dockerfile: deploy/Dockerfile, args: { EXTRAS: "all" } }
    volumes: ["certs:/certs:ro", "results:/results"]
    command: ["sim", "paper-unicycle", "--mission", "--out", "/results", "--duration", "3600",
              "--zenoh-config", "/etc/zswarm/world.json5", "--zenoh-connect", "tls/127.0.0.1:7447",
              "--zenoh-certs", "/certs", "--can-interface", "zswarm_udp"]
  agent1:
    <<: *agent
    command: ["agent", "--id", "1", "paper-unicycle", "--zenoh-config", "/etc/zswarm/agent.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs", "--can-interface", "zswarm_udp"]
  agent2:
    <<: *agent
    command: ["agent", "--id", "2", "paper-unicycle", "--zenoh-config", "/etc/zswarm/agent.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs", "--can-interface", "zswarm_udp"]
  agent3:
    <<: *agent
    command: ["agent", "--id", "3", "paper-unicycle", "--zenoh-config", "/etc/zswarm/agent.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs", "--can-interface", "zswarm_udp"]
  agent4:
    <<: *agent
    command: ["agent", "--id", "4", "paper-unicycle", "--zenoh-config", "/etc/zswarm/agent.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs", "--can-interface", "zswarm_udp"]
