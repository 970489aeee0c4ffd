# The job API of the farm: N uplift-server replicas sharing ONE queue in PostgreSQL
# (UPLIFT_JOBS_DB) and ONE data directory (uplift-jobs-data, ReadWriteMany) for uploads and
# artifacts. Any replica takes a submission, any idle replica claims the oldest queued job
# (SELECT ... FOR UPDATE SKIP LOCKED), holds it under a lease renewed by heartbeats, and commits
# the outcome only while it still holds the lease (the attempt number is the fencing token).
# A replica that dies loses its lease (UPLIFT_JOB_LEASE_MS) and another one runs its job again;
# on SIGTERM a replica gives its running jobs back to the queue at once.
#
# The database: the Service of a CloudNativePG cluster (deploy/k8s/postgres/, whose operator
# writes the Secret uplift-jobs-db-app with key `uri`), or an external PostgreSQL ≥ 13 whose URL
# you put in a Secret of that name and key yourself (deploy/README.md). Scale with
# `kubectl -n uplift scale deployment/uplift-jobs --replicas=N`: each replica runs
# UPLIFT_MAX_CONCURRENT_JOBS textures at once.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: uplift-jobs
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: jobs-api
spec:
  replicas: 3
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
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
      # preStop 5 s + drain 45 s; running jobs are released to the queue at SIGTERM.
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: uplift
              app.kubernetes.io/component: jobs-api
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
            - name: UPLIFT_JOBS
              value: "true"
            # The shared queue: postgres://user:password@host:5432/db (CloudNativePG's app
            # Secret; for an external database create it by hand, deploy/README.md).
            - name: UPLIFT_JOBS_DB
              valueFrom:
                secretKeyRef:
                  name: uplift-jobs-db-app
                  key: uri
            # Uploads and artifacts on the volume every replica mounts.
            - name: UPLIFT_DATA_DIR
              value: /var/lib/uplift
            # A dead replica's job is claimed again this long after its last heartbeat.
            - name: UPLIFT_JOB_LEASE_MS
              value: "30000"
            - name: UPLIFT_MAX_CONCURRENT_JOBS
              value: "1"
            # The replica's name in the job records: the pod's (the default, HOSTNAME-pid, is
            # the same with the pid appended).
            - name: UPLIFT_REPLICA_ID
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            - name: UPLIFT_CACHE_DIR
              value: /var/cache/uplift
            - name: RUST_LOG
              value: info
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
            - name: models
              mountPath: /models
              readOnly: true
            - name: cache
              mountPath: /var/cache/uplift
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: uplift-jobs-data
        - name: models
          persistentVolumeClaim:
            claimName: uplift-models
            readOnly: true
        - name: cache
          emptyDir:
            sizeLimit: 64Mi
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
