# A render in 8 shards as a Kubernetes Indexed Job: pod I renders shard I of 8 to the shared
# volume, continuing its part if a previous pod left one (a pod evicted or preempted gets
# SIGTERM first, and roulette writes its part before it goes). Merge once the Job completes:
#
#     kubectl apply -f docs/cluster/k8s-render.yaml
#     kubectl wait --for=condition=complete job/roulette-render --timeout=24h
#     roulette merge /data/parts/part-*.rpart -o image.exr      # on a machine with the volume
#
# The image needs roulette on its PATH (e.g. built with `cargo install --path .`) and the
# scene on the volume.
apiVersion: batch/v1
kind: Job
metadata:
  name: roulette-render
spec:
  completions: 8
  parallelism: 8
  completionMode: Indexed
  backoffLimit: 16
  template:
    spec:
      restartPolicy: OnFailure
      terminationGracePeriodSeconds: 120
      containers:
        - name: roulette
          image: your-registry/roulette:latest
          resources:
            requests: { cpu: "8" }
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -e
              mkdir -p /data/parts
              part=/data/parts/part-$JOB_COMPLETION_INDEX.rpart
              if [ -f "$part" ]; then
                exec roulette render --resume "$part" --threads 8 --checkpoint-every 300 --quiet
              fi
              exec roulette render /data/scene.xml --spp 4096 --shard "$JOB_COMPLETION_INDEX/8" \
                -o "$part" --threads 8 --checkpoint-every 300 --quiet
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: roulette-data }
