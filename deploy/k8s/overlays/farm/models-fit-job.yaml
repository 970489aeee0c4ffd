# Fills uplift-models with the Munsell-constrained sRGB model if it is not there yet (~6 s on
# 2 cores). Idempotent: re-applying the overlay after the Job was cleaned up re-runs it and it
# exits at once. `uplift fit` writes a temporary file and renames it: no replica sees half a file.
apiVersion: batch/v1
kind: Job
metadata:
  name: uplift-models-fit
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: models
spec:
  backoffLimit: 3
  ttlSecondsAfterFinished: 3600
  template:
    metadata:
      labels:
        app.kubernetes.io/name: uplift
        app.kubernetes.io/component: models
    spec:
      restartPolicy: OnFailure
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: fit
          image: uplift
          imagePullPolicy: IfNotPresent
          command:
            - /bin/sh
            - -c
            - |
              set -eu
              out=/models/munsell.uplift
              if [ -f "$out" ]; then echo "$out exists; nothing to do"; exit 0; fi
              uplift fit --atlas munsell --quiet --with-cache --out "$out" --report /models/munsell.fit.json
              uplift inspect "$out"
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              cpu: "2"
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            runAsNonRoot: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: models
              mountPath: /models
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: models
          persistentVolumeClaim:
            claimName: uplift-models
        - name: tmp
          emptyDir: {}
