# One address for pipelines: /v1/jobs (and everything under it) goes to the single job replica,
# every other route to the stateless query replicas (Service uplift-server, deploy/k8s/base).
# Without this Ingress, clients must use the uplift-jobs Service for `uplift remote texture ...`
# and uplift-server for queries; never send /v1/jobs to uplift-server: its replicas run with the
# job API off and answer 503.
# Set ingressClassName (and a host, TLS) for your controller; uploads are up to
# UPLIFT_MAX_UPLOAD_BYTES (512 MiB), so raise the controller's body limit for /v1/jobs (ingress-nginx:
# nginx.ingress.kubernetes.io/proxy-body-size).
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: uplift
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: ingress
spec:
  rules:
    - http:
        paths:
          - path: /v1/jobs
            pathType: Prefix
            backend:
              service:
                name: uplift-jobs
                port:
                  name: http
          - path: /
            pathType: Prefix
            backend:
              service:
                name: uplift-server
                port:
                  name: http
