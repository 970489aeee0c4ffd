# Shared storage for a batch: the list (/data/textures.txt), the inputs (/data/in/...), the
# outputs (/data/out/..., spectral EXRs and previews) and, if wanted, studio models
# (/data/models/*.uplift). Every shard pod mounts it at once on different nodes, hence
# ReadWriteMany: a file-system class (NFS, CephFS, EFS, Filestore...); set storageClassName.
# Size for the textures: a 4096² spectral EXR is far larger than its 8-bit PNG.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: uplift-textures
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: batch
spec:
  accessModes:
    - ReadWriteMany
  resources:
    requests:
      storage: 500Gi
