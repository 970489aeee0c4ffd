# A render farm: thousands of nodes querying. 4 to 40 query replicas of 2 dedicated cores each
# (Guaranteed QoS), spread over nodes and zones, serving the studio's models from a shared
# read-only volume (uplift-models), which a one-off Job fills with the Munsell model; and the
# job API as a Deployment of N replicas sharing one PostgreSQL queue (UPLIFT_JOBS_DB from the
# Secret uplift-jobs-db-app: CloudNativePG's, deploy/k8s/postgres/, or yours for an external
# database) and one ReadWriteMany data volume, behind the Ingress (/v1/jobs to the job replicas).
#   kubectl create namespace uplift
#   kubectl apply -k deploy/k8s/overlays/farm
# Then add studio models to the volume (see deploy/README.md) and `kubectl -n uplift rollout
# restart deployment/uplift-server` to serve them.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

namespace: uplift

resources:
  - ../../base
  - models-pvc.yaml
  - models-fit-job.yaml
  - jobs-deployment.yaml
  - jobs-service.yaml
  - jobs-data-pvc.yaml
  - ingress.yaml

images:
  - name: uplift
    newName: registry.example.com/uplift
    newTag: 0.1.0

patches:
  - path: hpa.yaml
  - path: deployment.yaml
