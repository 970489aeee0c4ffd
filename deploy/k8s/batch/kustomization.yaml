# Batch texture processing for farms: an Indexed Job whose pods each run `uplift texture` (the
# local pipeline, no server) on one shard of a texture list on shared storage.
#   kubectl apply -k deploy/k8s/batch            # once per batch; see deploy/README.md
# A Job's pod template cannot change: delete the finished Job before the next batch
#   kubectl -n uplift delete job uplift-textures --ignore-not-found
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

namespace: uplift

labels:
  - pairs:
      app.kubernetes.io/part-of: uplift
    includeSelectors: false

resources:
  - textures-pvc.yaml
  - job.yaml

configMapGenerator:
  # The wrapper is a real file beside this one (deploy/validate.sh runs it against a stand-in
  # `uplift`); the name gets a content hash, so a running Job never sees a changed script.
  - name: uplift-shard
    files:
      - uplift-shard.sh

images:
  - name: uplift
    newName: registry.example.com/uplift
    newTag: 0.1.0
