# One stable address for every replica. Clients that keep connections alive stick to one pod
# per connection: farm clients should open a few connections each (or go through an L7 proxy)
# so that new replicas get traffic.
apiVersion: v1
kind: Service
metadata:
  name: uplift-server
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: query
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: query
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
