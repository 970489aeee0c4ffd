# Clients (`uplift remote texture submit ...`) use http://uplift-jobs.uplift.svc/ (or the
# Ingress); any replica answers any job.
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
# One job replica down at a time (drains, upgrades); its running jobs go back to the queue.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: uplift-jobs
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: jobs-api
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: uplift
      app.kubernetes.io/component: jobs-api
