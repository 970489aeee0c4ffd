apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: uplift-server
spec:
  minReplicas: 1
  maxReplicas: 3
