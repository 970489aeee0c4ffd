# A small studio or a test cluster: 1 to 3 query replicas of half a core each, serving the
# default model baked into the image (no volume needed).
#   kubectl create namespace uplift
#   kubectl apply -k deploy/k8s/overlays/small
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

namespace: uplift

resources:
  - ../../base

images:
  # Where `docker build -f deploy/Dockerfile -t ... .` was pushed.
  - name: uplift
    newName: registry.example.com/uplift
    newTag: 0.1.0

patches:
  - path: hpa.yaml
  - path: resources.yaml
