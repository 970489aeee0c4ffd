# Uploads and artifacts of the farm's job API, mounted read-write by every uplift-jobs replica
# (a replica whose directory is not this volume refuses to start: the database keeps the token
# of its data directory, `store-id`). ReadWriteMany: a file-system class (NFS, CephFS, EFS,
# Filestore...) with rename and fsync; set storageClassName to yours. No database lives here.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: uplift-jobs-data
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: jobs-data
spec:
  accessModes:
    - ReadWriteMany
  resources:
    requests:
      storage: 500Gi
