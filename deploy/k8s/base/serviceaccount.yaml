# The service never talks to the Kubernetes API: no token is mounted.
apiVersion: v1
kind: ServiceAccount
metadata:
  name: uplift-server
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: query
automountServiceAccountToken: false
