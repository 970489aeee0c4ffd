# Half a core and a little headroom over the ~120 MB the Munsell model takes.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: uplift-server
spec:
  template:
    spec:
      containers:
        - name: uplift-server
          resources:
            requests:
              cpu: 250m
              memory: 192Mi
            limits:
              cpu: "1"
              memory: 512Mi
