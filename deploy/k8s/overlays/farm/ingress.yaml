# One address for the farm: /v1/jobs (and everything under it) to the job replicas
# (jobs-deployment.yaml), every other route to the query replicas. Set ingressClassName (and a
# host, TLS) for your controller, and raise its body limit for /v1/jobs (uploads are up to
# UPLIFT_MAX_UPLOAD_BYTES, 512 MiB; ingress-nginx: nginx.ingress.kubernetes.io/proxy-body-size).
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
