# A `monitor sweep` campaign as a Kubernetes Indexed Job: pod k of `completions` runs
# `monitor sweep --shard k/N` into /results/shard-k on a shared volume, with `--resume`, so a
# pod that is evicted or retried carries on from its last finished run. When every index has
# succeeded, the merge Job below writes the files one unsharded run would, byte for byte.
#
#   docker build -f deploy/k8s/Dockerfile -t pendulum-hil:latest .   # then push it where the
#                                                                    # cluster pulls images
#   kubectl apply -f deploy/k8s/sweep-indexed-job.yaml
#   kubectl wait --for=condition=complete job/pendulum-sweep --timeout=24h
#   kubectl apply -f deploy/k8s/sweep-merge-job.yaml
#
# Keep N in three places equal: `completions`, `parallelism` (or fewer, to cap the pods at
# once) and the `/N` of `--shard`. Every pod must get the same campaign options.
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: pendulum-sweep-results
spec:
  accessModes: ["ReadWriteMany"]   # every pod writes its own shard directory
  resources:
    requests:
      storage: 5Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: pendulum-sweep
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 3          # retries per shard (Kubernetes >= 1.29)
  maxFailedIndexes: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: sweep
          image: pendulum-hil:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec monitor sweep
              --shard "${JOB_COMPLETION_INDEX}/8"
              --out "/results/shard-${JOB_COMPLETION_INDEX}"
              --resume --quiet --jobs 2
              --controller all
              --latency 0ms..20ms:1ms
              --noise-angle 0..2e-3:5e-4
              --seeds 8
          resources:
            requests:
              cpu: "2"
              memory: 512Mi
            limits:
              memory: 1Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: pendulum-sweep-results
