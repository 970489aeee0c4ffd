# The studio's model files (*.uplift, ~2 MB each), shared by every query replica (read-only)
# and written only by models-fit-job.yaml or an operator. ReadWriteMany: a file-system class
# (NFS, CephFS, EFS, Filestore...); set storageClassName to yours.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: uplift-models
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: models
spec:
  accessModes:
    - ReadWriteMany
  resources:
    requests:
      storage: 1Gi
