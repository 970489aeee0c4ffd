apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: uplift-server
spec:
  minReplicas: 4
  maxReplicas: 40
