# Farm replicas: 2 cores each, requests = limits (Guaranteed QoS: not evicted under node
# pressure, CPU not shared); spread over nodes and zones; models from the shared volume.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: uplift-server
spec:
  template:
    spec:
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: uplift
              app.kubernetes.io/component: query
        - maxSkew: 1
          topologyKey: topology.kubernetes.io/zone
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: uplift
              app.kubernetes.io/component: query
      initContainers:
        # The server refuses an empty --models-dir; wait (rather than crash-loop) until the
        # models-fit Job, or whoever fills the volume, has put a *.uplift file there.
        - name: wait-for-models
          image: uplift
          imagePullPolicy: IfNotPresent
          command:
            - /bin/sh
            - -c
            - |
              until ls /models/*.uplift >/dev/null 2>&1; do
                echo "waiting for a *.uplift model in /models (the uplift-models volume)"
                sleep 5
              done
              ls -l /models
          resources:
            requests:
              cpu: 10m
              memory: 16Mi
            limits:
              cpu: 100m
              memory: 32Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            runAsNonRoot: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: models
              mountPath: /models
              readOnly: true
      containers:
        - name: uplift-server
          env:
            - name: UPLIFT_MAX_CONCURRENT
              value: "2048"
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              cpu: "2"
              memory: 1Gi
          volumeMounts:
            # Replaces the image's baked /models; read-only, so replicas stay stateless.
            - name: models
              mountPath: /models
              readOnly: true
      volumes:
        - name: models
          persistentVolumeClaim:
            claimName: uplift-models
            readOnly: true
