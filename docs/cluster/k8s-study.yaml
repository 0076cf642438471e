# A study written with `roulette study SCENE --strategies … --spp N --runs K --plan /data/plan`
# run on Kubernetes: the reference as a Job, the strategies × runs jobs as an Indexed Job
# (set completions to the plan's "jobs"; pod I does `roulette study --job /data/plan I`),
# then the collection. Kubernetes has no dependencies between Jobs: wait in between.
#
#     kubectl apply -f docs/cluster/k8s-study.yaml -l step=reference
#     kubectl wait --for=condition=complete job/roulette-study-reference --timeout=24h
#     kubectl apply -f docs/cluster/k8s-study.yaml -l step=runs
#     kubectl wait --for=condition=complete job/roulette-study-runs --timeout=24h
#     kubectl apply -f docs/cluster/k8s-study.yaml -l step=collect
#
# The plan folder (and the scene) live on the shared volume; the report is
# /data/plan/index.html. The image needs roulette on its PATH.
apiVersion: batch/v1
kind: Job
metadata:
  name: roulette-study-reference
  labels: { step: reference }
spec:
  backoffLimit: 4
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: roulette
          image: your-registry/roulette:latest
          resources: { requests: { cpu: "8" } }
          command: ["roulette", "study", "--job", "/data/plan", "reference", "--threads", "8", "--quiet"]
          volumeMounts: [{ name: data, mountPath: /data }]
      volumes: [{ name: data, persistentVolumeClaim: { claimName: roulette-data } }]
---
apiVersion: batch/v1
kind: Job
metadata:
  name: roulette-study-runs
  labels: { step: runs }
spec:
  completions: 12          # the plan's "jobs" (strategies × runs)
  parallelism: 12
  completionMode: Indexed
  backoffLimit: 24
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: roulette
          image: your-registry/roulette:latest
          # Equal-time studies: give every pod the same CPU (and nodes of one kind), since
          # each run's budget is its own render seconds.
          resources: { requests: { cpu: "8" }, limits: { cpu: "8" } }
          command: ["/bin/sh", "-c"]
          args: ["exec roulette study --job /data/plan \"$JOB_COMPLETION_INDEX\" --threads 8 --quiet"]
          volumeMounts: [{ name: data, mountPath: /data }]
      volumes: [{ name: data, persistentVolumeClaim: { claimName: roulette-data } }]
---
apiVersion: batch/v1
kind: Job
metadata:
  name: roulette-study-collect
  labels: { step: collect }
spec:
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: roulette
          image: your-registry/roulette:latest
          command: ["roulette", "study", "--collect", "/data/plan"]
          volumeMounts: [{ name: data, mountPath: /data }]
      volumes: [{ name: data, persistentVolumeClaim: { claimName: roulette-data } }]
