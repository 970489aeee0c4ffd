# The farm job API's database, run by the CloudNativePG operator (https://cloudnative-pg.io):
# three PostgreSQL instances (one primary, two streaming replicas, automatic failover). The
# operator creates the Service uplift-jobs-db-rw (always the primary) and the Secret
# uplift-jobs-db-app whose key `uri` the job replicas read as UPLIFT_JOBS_DB
# (deploy/k8s/overlays/farm/jobs-deployment.yaml). Install the operator first, then:
#   kubectl -n uplift apply -f deploy/k8s/postgres/cloudnativepg-cluster.yaml
#   kubectl -n uplift wait --for=condition=Ready cluster/uplift-jobs-db --timeout=10m
# Not part of a kustomization (its kind is the operator's CRD, unknown to plain Kubernetes);
# deploy/validate.sh checks that its names match what the farm overlay reads.
apiVersion: postgresql.cnpg.io/v1
kind: Cluster
metadata:
  name: uplift-jobs-db
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: jobs-db
spec:
  instances: 3
  # The job tables are small (one row per job, one per claim); the artifacts are on the data
  # volume, not here.
  storage:
    size: 10Gi
  bootstrap:
    initdb:
      database: uplift
      owner: uplift
  postgresql:
    parameters:
      max_connections: "200"
  resources:
    requests:
      cpu: 500m
      memory: 512Mi
    limits:
      cpu: "2"
      memory: 1Gi
