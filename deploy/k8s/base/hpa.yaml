# Scales the query replicas on CPU (queries are CPU- and memory-bandwidth-bound; memory per
# replica is flat). Bounds per overlay: small 1..3, farm 4..40.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: uplift-server
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: query
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: uplift-server
  minReplicas: 2
  maxReplicas: 6
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    # Farm load arrives in waves (a render starts thousands of tasks at once): scale up at once,
    # scale down slowly.
    scaleUp:
      stabilizationWindowSeconds: 0
      policies:
        - type: Percent
          value: 100
          periodSeconds: 15
        - type: Pods
          value: 4
          periodSeconds: 15
      selectPolicy: Max
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - type: Percent
          value: 25
          periodSeconds: 60
