# Clients (`uplift remote texture submit ...`) use http://uplift-jobs.uplift.svc/.
apiVersion: v1
kind: Service
metadata:
  name: uplift-jobs
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: jobs-api
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: jobs-api
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
---
# The StatefulSet's governing (headless) Service: a stable name for the one pod.
apiVersion: v1
kind: Service
metadata:
  name: uplift-jobs-headless
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: jobs-api
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: jobs-api
  ports:
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
