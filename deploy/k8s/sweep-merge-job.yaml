# Merges the shards of deploy/k8s/sweep-indexed-job.yaml into /results/merged (apply it once
# that Job is complete).
apiVersion: batch/v1
kind: Job
metadata:
  name: pendulum-sweep-merge
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: pendulum-hil:latest
          command: ["/bin/sh", "-c"]
          args:
            - exec monitor merge /results/shard-* --out /results/merged
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: pendulum-sweep-results
