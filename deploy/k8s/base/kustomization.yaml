# The query service: stateless uplift-server replicas behind a Service, scaled on CPU by an HPA.
# Render: kubectl kustomize deploy/k8s/base (or an overlay: deploy/k8s/overlays/small|farm).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

labels:
  - pairs:
      app.kubernetes.io/part-of: uplift
    includeSelectors: false

resources:
  - serviceaccount.yaml
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - pdb.yaml
