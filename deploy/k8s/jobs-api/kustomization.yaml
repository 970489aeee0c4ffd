# The job API (POST /v1/jobs: texture uploads, progress, artifacts) for a single node: ONE
# uplift-server replica with a persistent volume for its embedded store (job records in an
# embedded database plus the artifacts directory). See statefulset.yaml for why one, and
# deploy/README.md for what to use beyond one node.
# Its Ingress (ingress.yaml) is the one address clients use: /v1/jobs goes to this replica,
# everything else to the query Service of deploy/k8s/base (apply both into namespace uplift).
#   kubectl apply -k deploy/k8s/jobs-api
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

namespace: uplift

labels:
  - pairs:
      app.kubernetes.io/part-of: uplift
    includeSelectors: false

resources:
  - statefulset.yaml
  - service.yaml
  - ingress.yaml

images:
  - name: uplift
    newName: registry.example.com/uplift
    newTag: 0.1.0
