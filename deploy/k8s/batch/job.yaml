# The texture batch as an Indexed Job: `completions` shards of the list, `parallelism` of them
# running at once, spread over the nodes. Each pod gets JOB_COMPLETION_INDEX from Kubernetes and
# runs uplift-shard.sh, which runs `uplift texture` on its share of /data/textures.txt.
# Throughput grows with parallelism until the shared storage is the limit (deploy/README.md).
apiVersion: batch/v1
kind: Job
metadata:
  name: uplift-textures
  labels:
    app.kubernetes.io/name: uplift
    app.kubernetes.io/component: batch
spec:
  completionMode: Indexed
  # Keep SHARDS (below) equal to completions; deploy/validate.sh checks it.
  completions: 64
  parallelism: 16
  # Retries count per shard: one bad node does not fail the whole batch.
  backoffLimitPerIndex: 2
  podFailurePolicy:
    rules:
      # Exit 2 is bad input (a malformed list, an unreadable texture): retrying cannot help.
      - action: FailIndex
        onExitCodes:
          containerName: texture
          operator: In
          values: [2]
      # Evictions, preemption and node drains are not the shard's fault: retry without counting.
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
            status: "True"
  ttlSecondsAfterFinished: 604800
  template:
    metadata:
      labels:
        app.kubernetes.io/name: uplift
        app.kubernetes.io/component: batch
    spec:
      restartPolicy: Never
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      # One shard per node where the cluster allows it, so the batch spreads over the farm.
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: uplift
              app.kubernetes.io/component: batch
          matchLabelKeys:
            - batch.kubernetes.io/controller-uid
      containers:
        - name: texture
          image: uplift
          imagePullPolicy: IfNotPresent
          command: ["/bin/sh", "/opt/uplift-shard/uplift-shard.sh"]
          env:
            - name: SHARDS
              value: "64"
            - name: TEXTURE_LIST
              value: /data/textures.txt
            - name: INPUT_ROOT
              value: /data/in
            - name: OUTPUT_ROOT
              value: /data/out
            # The default model baked into the image; a studio model: /data/models/NAME.uplift.
            - name: TEXTURE_MODEL
              value: /models/munsell.uplift
            - name: TEXTURES_PER_CALL
              value: "16"
            - name: UPLIFT_CACHE_DIR
              value: /tmp/uplift-cache
            - name: TMPDIR
              value: /tmp
          # A 4096² 8-bit texture to a spectral EXR and three previews: ≤ 30 s on 2 cores,
          # peak ≤ 2 GB (the texture pipeline's target; see deploy/README.md).
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              cpu: "2"
              memory: 3Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            runAsNonRoot: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
            - name: script
              mountPath: /opt/uplift-shard
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: uplift-textures
        - name: script
          configMap:
            name: uplift-shard
            defaultMode: 0555
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
