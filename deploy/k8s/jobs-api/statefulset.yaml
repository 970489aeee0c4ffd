# The job API: one replica, on purpose.
#
# Its store is embedded (an SQLite database file next to the artifacts directory): one
# process owns the file, writes go through that process's lock, and the database is not safe to
# share over a network file system. A second replica would need its own volume and would then
# know nothing of the first one's jobs. So: exactly one pod, and a StatefulSet rather than a
# Deployment because it gives at-most-one semantics — on a rolling update or a lost node the old
# pod is gone (or confirmed gone) before the new one starts and mounts the ReadWriteOnce volume;
# a Deployment, even with strategy Recreate, can briefly run two pods when a node is only
# unreachable. No HPA and no PodDisruptionBudget: it cannot scale out, and a budget of zero
# disruptions would block every node drain (a drain costs a restart; queued and interrupted jobs
# resume from the store).
#
# Beyond one node: the farm overlay (deploy/k8s/overlays/farm) runs the job API as a Deployment
# of N replicas sharing a PostgreSQL queue (UPLIFT_JOBS_DB) and a ReadWriteMany data volume;
# farm batches can also go through the Indexed Job (deploy/k8s/batch), which needs no server and
# no database. Single-colour and batch queries go to the stateless query Deployment
# (deploy/k8s/base), which scales freely.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: uplift-jobs
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: jobs-api
spec:
  replicas: 1
  serviceName: uplift-jobs-headless
  podManagementPolicy: OrderedReady
  updateStrategy:
    type: RollingUpdate
  persistentVolumeClaimRetentionPolicy:
    whenDeleted: Retain
    whenScaled: Retain
  selector:
    matchLabels:
      app.kubernetes.io/name: uplift
      app.kubernetes.io/component: jobs-api
  template:
    metadata:
      labels:
        app.kubernetes.io/name: uplift
        app.kubernetes.io/component: jobs-api
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      # Running texture jobs are interrupted at SIGTERM and run again (or resume) after the
      # restart; in-flight HTTP requests get the server's drain (UPLIFT_SHUTDOWN_GRACE_MS).
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: uplift-server
          image: uplift
          imagePullPolicy: IfNotPresent
          args:
            - --listen
            - 0.0.0.0:8080
            - --models-dir
            - /models
            - --log-json
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          env:
            - name: UPLIFT_TOKEN
              valueFrom:
                secretKeyRef:
                  name: uplift-token
                  key: token
                  optional: true
            - name: UPLIFT_SHUTDOWN_GRACE_MS
              value: "45000"
            # The job API is opt-in (--jobs): this one-replica service is the only place it is on.
            - name: UPLIFT_JOBS
              value: "true"
            # The job store and artifacts live on the volume.
            - name: UPLIFT_DATA_DIR
              value: /var/lib/uplift
            - name: UPLIFT_CACHE_DIR
              value: /var/cache/uplift
            - name: RUST_LOG
              value: info
          # A 4096² 8-bit texture: ≤ 30 s and ≤ 2 GB peak on 2 cores (the texture pipeline's
          # target); two concurrent jobs fit in the limit.
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              cpu: "4"
              memory: 4Gi
          startupProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 90
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 2
            failureThreshold: 3
          lifecycle:
            preStop:
              exec:
                command: ["/bin/sleep", "5"]
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            runAsNonRoot: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /var/lib/uplift
            - name: cache
              mountPath: /var/cache/uplift
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: cache
          emptyDir:
            sizeLimit: 64Mi
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
  volumeClaimTemplates:
    - metadata:
        name: data
        labels:
          app.kubernetes.io/name: uplift
          app.kubernetes.io/component: jobs-api
      spec:
        # ReadWriteOnce, block-backed (not NFS): the embedded database wants local file locking
        # and fsync semantics.
        accessModes:
          - ReadWriteOnce
        resources:
          requests:
            storage: 100Gi
