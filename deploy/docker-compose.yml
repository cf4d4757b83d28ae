# zswarm as containers: the router, the world, one service per agent (robot id per service), secure:
# mutual TLS and the router's access control. The certificates are made at start by the one-shot `certs`
# service into a named volume (never baked into the image); every other service mounts it read-only.
# The world and the agents share the router container's network namespace so the loopback-only CAN bus
# (zswarm_udp) connects them; on real robots each agent uses socketcan on its own can0 instead.
name: zswarm
x-zswarm: &zswarm
  image: zswarm:latest
  build: { context: .., dockerfile: deploy/Dockerfile }
  volumes:
    - ./zenoh:/etc/zswarm:ro
    - certs:/certs:ro
  restart: on-failure
volumes:
  certs: {}
services:
  certs:
    image: zswarm:latest
    build: { context: .., dockerfile: deploy/Dockerfile }
    volumes: ["certs:/certs"]
    command: ["certs", "/certs", "--swarm", "default", "--robots", "4", "--listen", "tls/0.0.0.0:7447"]
    restart: "no"
  router:
    <<: *zswarm
    depends_on: { certs: { condition: service_completed_successfully } }
    command: ["router", "--zenoh-config", "/etc/zswarm/router.json5", "--zenoh-certs", "/certs",
              "--swarm", "default", "--robots", "4"]
    ports: ["127.0.0.1:7447:7447"]
  mission:
    <<: *zswarm
    network_mode: "service:router"
    depends_on: [router]
    command: ["mission", "paper-unicycle", "--lead", "8", "--zenoh-config", "/etc/zswarm/world.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs"]
  world:
    <<: *zswarm
    network_mode: "service:router"
    depends_on: [router, mission]
    command: ["sim", "paper-unicycle", "--mission", "--zenoh-config", "/etc/zswarm/world.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs",
              "--can-interface", "zswarm_udp", "--duration", "3600"]
  agent1:
    <<: *zswarm
    network_mode: "service:router"
    depends_on: [router, world]
    command: ["agent", "--id", "1", "paper-unicycle", "--zenoh-config", "/etc/zswarm/agent.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs",
              "--can-interface", "zswarm_udp"]
  agent2:
    <<: *zswarm
    network_mode: "service:router"
    depends_on: [router, world]
    command: ["agent", "--id", "2", "paper-unicycle", "--zenoh-config", "/etc/zswarm/agent.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs",
              "--can-interface", "zswarm_udp"]
  agent3:
    <<: *zswarm
    network_mode: "service:router"
    depends_on: [router, world]
    command: ["agent", "--id", "3", "paper-unicycle", "--zenoh-config", "/etc/zswarm/agent.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs",
              "--can-interface", "zswarm_udp"]
  agent4:
    <<: *zswarm
    network_mode: "service:router"
    depends_on: [router, world]
    command: ["agent", "--id", "4", "paper-unicycle", "--zenoh-config", "/etc/zswarm/agent.json5",
              "--zenoh-connect", "tls/127.0.0.1:7447", "--zenoh-certs", "/certs",
              "--can-interface", "zswarm_udp"]
