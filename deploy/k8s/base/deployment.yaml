# uplift-server, the query service. Replicas are stateless: models are read-only (here the
# default model baked into the image at /models; the farm overlay mounts a read-only volume over
# it), so any replica answers any request and the HPA may add or remove them freely.
# The job API stays off here (no --jobs, no UPLIFT_JOBS): each replica would keep its own job
# store, and a job submitted to one would be a 404 on the others. /v1/jobs goes to the
# one-replica job service instead (deploy/k8s/jobs-api, whose Ingress routes it there).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: uplift-server
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: query
spec:
  # No spec.replicas on purpose: the HorizontalPodAutoscaler (hpa.yaml, bounds set per overlay)
  # owns the count; a value here would reset it on every `kubectl apply`.
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: uplift
      app.kubernetes.io/component: query
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 25%
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: uplift
        app.kubernetes.io/component: query
      annotations:
        # Conventional scrape hints. With UPLIFT_TOKEN set, /metrics needs the bearer token too.
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      serviceAccountName: uplift-server
      automountServiceAccountToken: false
      enableServiceLinks: false
      # Shutdown budget: preStop sleep (5 s, while endpoints drop the pod) + the server's drain
      # (UPLIFT_SHUTDOWN_GRACE_MS = 20 s; in-flight requests are bounded by UPLIFT_TIMEOUT_MS
      # = 10 s anyway) = 25 s, inside the 30 s grace period.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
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
            # Optional bearer token for every route but /healthz and /readyz:
            #   kubectl -n uplift create secret generic uplift-token --from-literal=token=...
            - name: UPLIFT_TOKEN
              valueFrom:
                secretKeyRef:
                  name: uplift-token
                  key: token
                  optional: true
            - name: UPLIFT_TIMEOUT_MS
              value: "10000"
            - name: UPLIFT_SHUTDOWN_GRACE_MS
              value: "20000"
            - name: UPLIFT_MAX_CONCURRENT
              value: "1024"
            # Only used if the server is started with no model (then it fits the default here).
            - name: UPLIFT_CACHE_DIR
              value: /var/cache/uplift
            - name: RUST_LOG
              value: info
          # Sizing (deploy/README.md): the Munsell model loads in ~0.5 s and takes ~100-120 MB
          # resident; request buffers come on top (~30-65 MB per 100,000-colour batch). Two cores
          # serve tens of thousands of single-colour requests/s. The HPA's 70 % is measured against
          # the CPU request; the limit (4× the request) lets a burst run on up to 2 cores before
          # new replicas are up.
          resources:
            requests:
              cpu: 500m
              memory: 256Mi
            limits:
              cpu: "2"
              memory: 1Gi
          # Start-up: ready once the models are loaded (~0.5 s for the baked model). Generous
          # enough (90 × 2 s = 3 min) for a first fit of the default model (~6 s on 2 free cores,
          # much longer on a throttled 500m request) should the server be run with no model.
          startupProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 90
          # 503 until the models are loaded, and again from SIGTERM on (draining).
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          # Alive: answers as soon as the port is bound, independent of model loading.
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 2
            failureThreshold: 3
          lifecycle:
            # Keep serving while the endpoint removal reaches every kube-proxy / load balancer;
            # SIGTERM (and the drain) follows.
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
            - name: cache
              mountPath: /var/cache/uplift
            - name: tmp
              mountPath: /tmp
      volumes:
        # The default model's fit cache (1.7 MB; unused when models are given).
        - name: cache
          emptyDir:
            sizeLimit: 64Mi
        - name: tmp
          emptyDir:
            sizeLimit: 64Mi
