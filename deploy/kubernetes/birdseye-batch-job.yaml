# A fleet batch as a Kubernetes Indexed Job: pod K of N (JOB_COMPLETION_INDEX) runs the
# manifest's drives at positions i with i mod N = K (`birdseye batch --shard auto`), each into
# /data/out/<id>/ on a volume every pod shares. A pod that fails is retried for its index only
# (backoffLimitPerIndex); a retried pod skips the drives already complete.
#
#   docker build -t registry.example.com/birdseye:0.1.0 .     (the Dockerfile at the repo root)
#   kubectl apply -f deploy/kubernetes/birdseye-batch-job.yaml
#   birdseye merge /data/out --manifest /data/drives.jsonl -o fleet.json
#
# The claim birdseye-data holds drives.jsonl and the footage and takes the outputs; pods on
# several nodes need it ReadWriteMany (NFS, CephFS, EFS, Filestore).
#
# completions, parallelism and --shard-count go together: change all three. GPU nodes: one GPU
# per pod (the nvidia.com/gpu limit); CPU-only clusters: drop that limit and set
# BIRDSEYE_BACKEND to cpu.
#
# Kept to plain block YAML (maps, lists, scalars) so tests/batch.rs checks its structure
# without a YAML library.
apiVersion: batch/v1
kind: Job
metadata:
  name: birdseye-batch
  labels:
    app: birdseye-batch
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 4
  backoffLimitPerIndex: 2
  maxFailedIndexes: 16
  template:
    metadata:
      labels:
        app: birdseye-batch
    spec:
      restartPolicy: Never
      containers:
        - name: birdseye
          image: registry.example.com/birdseye:0.1.0
          command:
            - birdseye
            - batch
            - --manifest
            - /data/drives.jsonl
            - --out
            - /data/out
            - --shard
            - auto
            - --shard-count
            - "16"
          env:
            - name: BIRDSEYE_BACKEND
              value: auto
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 8Gi
              nvidia.com/gpu: "1"
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: birdseye-data
