# Voluntary disruptions (node drains, cluster upgrades) take at most one replica at a time.
# maxUnavailable rather than minAvailable, so that a one-replica overlay can still be drained.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: uplift-server
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: query
spec:
  maxUnavailable: 1
  unhealthyPodEvictionPolicy: AlwaysAllow
  selector:
    matchLabels:
      app.kubernetes.io/name: uplift
      app.kubernetes.io/component: query
