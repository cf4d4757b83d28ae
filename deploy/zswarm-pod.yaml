# GENERATED from deploy/docker-compose.yml by `python -m zswarm.deploy.containers.kube`: edit the compose
# file, then render this again (a test keeps the two equal). Run: podman play kube deploy/zswarm-pod.yaml
apiVersion: v1
kind: Pod
metadata:
  name: zswarm
  labels:
    app: zswarm
spec:
  restartPolicy: Never
  terminationGracePeriodSeconds: 10
  initContainers:
  - name: certs
    image: localhost/zswarm-agent:latest
    args:
    - certs
    - /certs
    - --swarm
    - default
    - --robots
    - '4'
    volumeMounts:
    - name: certs
      mountPath: /certs
  containers:
  - name: router
    image: localhost/zswarm-agent:latest
    args:
    - router
    - --zenoh-config
    - /etc/zswarm/router.json5
    - --zenoh-certs
    - /certs
    - --swarm
    - default
    - --robots
    - '4'
    volumeMounts:
    - name: certs
      mountPath: /certs
      readOnly: true
  - name: mission
    image: localhost/zswarm-agent:latest
    args:
    - mission
    - paper-unicycle
    - --lead
    - '15'
    - --zenoh-config
    - /etc/zswarm/world.json5
    - --zenoh-connect
    - tls/127.0.0.1:7447
    - --zenoh-certs
    - /certs
    volumeMounts:
    - name: certs
      mountPath: /certs
      readOnly: true
  - name: world
    image: localhost/zswarm:latest
    args:
    - sim
    - paper-unicycle
    - --mission
    - --out
    - /results
    - --duration
    - '3600'
    - --zenoh-config
    - /etc/zswarm/world.json5
    - --zenoh-connect
    - tls/127.0.0.1:7447
    - --zenoh-certs
    - /certs
    - --can-interface
    - zswarm_udp
    volumeMounts:
    - name: certs
      mountPath: /certs
      readOnly: true
    - name: results
      mountPath: /results
    livenessProbe:
      exec:
        command:
        - zswarm-healthy
      periodSeconds: 2
      timeoutSeconds: 2
      failureThreshold: 2
      initialDelaySeconds: 30
  - name: agent1
    image: localhost/zswarm-agent:latest
    args:
    - agent
    - --id
    - '1'
    - paper-unicycle
    - --zenoh-config
    - /etc/zswarm/agent.json5
    - --zenoh-connect
    - tls/127.0.0.1:7447
    - --zenoh-certs
    - /certs
    - --can-interface
    - zswarm_udp
    volumeMounts:
    - name: certs
      mountPath: /certs
      readOnly: true
    livenessProbe:
      exec:
        command:
        - zswarm-healthy
      periodSeconds: 2
      timeoutSeconds: 2
      failureThreshold: 2
      initialDelaySeconds: 30
  - name: agent2
    image: localhost/zswarm-agent:latest
    args:
    - agent
    - --id
    - '2'
    - paper-unicycle
    - --zenoh-config
    - /etc/zswarm/agent.json5
    - --zenoh-connect
    - tls/127.0.0.1:7447
    - --zenoh-certs
    - /certs
    - --can-interface
    - zswarm_udp
    volumeMounts:
    - name: certs
      mountPath: /certs
      readOnly: true
    livenessProbe:
      exec:
        command:
        - zswarm-healthy
      periodSeconds: 2
      timeoutSeconds: 2
      failureThreshold: 2
      initialDelaySeconds: 30
  - name: agent3
    image: localhost/zswarm-agent:latest
    args:
    - agent
    - --id
    - '3'
    - paper-unicycle
    - --zenoh-config
    - /etc/zswarm/agent.json5
    - --zenoh-connect
    - tls/127.0.0.1:7447
    - --zenoh-certs
    - /certs
    - --can-interface
    - zswarm_udp
    volumeMounts:
    - name: certs
      mountPath: /certs
      readOnly: true
    livenessProbe:
      exec:
        command:
        - zswarm-healthy
      periodSeconds: 2
      timeoutSeconds: 2
      failureThreshold: 2
      initialDelaySeconds: 30
  - name: agent4
    image: localhost/zswarm-agent:latest
    args:
    - agent
    - --id
    - '4'
    - paper-unicycle
    - --zenoh-config
    - /etc/zswarm/agent.json5
    - --zenoh-connect
    - tls/127.0.0.1:7447
    - --zenoh-certs
    - /certs
    - --can-interface
    - zswarm_udp
    volumeMounts:
    - name: certs
      mountPath: /certs
      readOnly: true
    livenessProbe:
      exec:
        command:
        - zswarm-healthy
      periodSeconds: 2
      timeoutSeconds: 2
      failureThreshold: 2
      initialDelaySeconds: 30
  volumes:
  - name: certs
    emptyDir: {}
  - name: results
    emptyDir: {}
