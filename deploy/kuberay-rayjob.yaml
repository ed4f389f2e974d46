# One training run of rllib-encircle as a KubeRay RayJob: KubeRay starts a Ray cluster (1 head pod,
# 2 worker pods), submits the entrypoint, and deletes the cluster when the job ends.
#
#   kubectl create secret generic wandb --from-literal=api-key="$WANDB_API_KEY"   # optional
#   kubectl apply -f deploy/kuberay-rayjob.yaml
#   kubectl logs -f -l app.kubernetes.io/instance=encircle-stationary,ray.io/node-type=head -c ray-job-submitter
#   kubectl port-forward "$HEAD_POD" 8265:8265   # the dashboard on localhost:8265 (docs/cluster.md)
#
# Needs the KubeRay operator (ray.io/v1 API; KubeRay >= 1.5 for submissionMode SidecarMode) and, for the
# NetworkPolicy (the third document) to take effect, a network plugin that enforces NetworkPolicies.
# docs/cluster.md explains the sizing and the network design.
#
# Network: closed by default. The Ray dashboard's Jobs API runs any command for whoever reaches port 8265
# (and the Ray client port 10001 and the GCS 6379 run code as well), so only the cluster's own pods may
# connect to its pods, plus the KubeRay operator to the dashboard port, and nothing else (NetworkPolicy
# encircle-stationary-ray below). The head Service is a ClusterIP and no Ingress is made. You reach the
# dashboard with `kubectl port-forward`, which enters the pod's own network namespace and so needs no rule.
#
# IMAGE: ghcr.io/rllib-encircle/rllib-encircle:0.1.0 is a placeholder for wherever you pushed the image
# built from ./Dockerfile (`docker build -t REGISTRY/rllib-encircle:0.1.0 .`); it appears twice below
# (head and workers) and both must be the same image. Its Ray version must equal rayVersion.
#
# Run storage: /mnt/runs is a PersistentVolumeClaim (the second document of this file) mounted on the
# head and on every worker. `--config` runs go through Ray Tune, which writes checkpoints from whichever
# node runs the trial and checks that every node sees the storage folder, so the claim must be
# ReadWriteMany (a storage class backed by NFS, EFS, Filestore, Azure Files, CephFS, ...): a folder on the
# head alone fails at the first checkpoint when the trial lands on a worker. The claim outlives the
# cluster, which is deleted when the job finishes. `kubectl delete -f` on this file deletes the claim
# too; delete only the RayJob (`kubectl delete rayjob encircle-stationary`) to keep the runs.
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: encircle-stationary
  labels:
    app.kubernetes.io/name: rllib-encircle
spec:
  # Runs on the head pod, in the image's working dir /home/ray/rllib-encircle (tune_configs/ is there);
  # the run goes to /mnt/runs/NAME (see `encircle train --help`). Add --wandb to log to W&B.
  entrypoint: encircle train --config tune_configs/table1_best.yaml --out /mnt/runs/table1_best --address auto --num-env-runners 9 --num-cpus-per-env-runner 1
  # The submitter (`ray job submit` + `ray job logs --follow`) runs as the container ray-job-submitter inside
  # the head pod and reaches the dashboard at 127.0.0.1:8265, so no submitter pod needs the network
  # (the default K8sJobMode starts a Kubernetes Job that calls http://HEAD-SVC:8265 from another pod).
  submissionMode: SidecarMode
  shutdownAfterJobFinishes: true
  # Keep the finished cluster 10 minutes for a look at the dashboard and logs, then delete it.
  ttlSecondsAfterFinished: 600
  # A failed run is not retried: a retry would start a new run, not resume this one
  # (resume by hand: `encircle train --resume RUN_DIR`, see docs/cluster.md).
  backoffLimit: 0
  rayClusterSpec:
    rayVersion: "2.60.1"
    headGroupSpec:
      serviceType: ClusterIP # reachable inside the Kubernetes cluster only (no NodePort, no LoadBalancer)
      rayStartParams:
        # Ray's CPUs: 2 + 2 x 4 = 10 = 1 (the trial's algorithm + learner) + up to 9 runners at 1 CPU.
        num-cpus: "2"
        # Why not 127.0.0.1: in every submission mode the KubeRay operator reads the job's status from the
        # dashboard over the pod network, at the head Service (RayJob status.dashboardURL), and without an
        # answer it marks a finished job Failed 30 s after the submitter ends (KubeRay 1.5-1.7,
        # rayjob_controller.go). Left out, KubeRay binds it to all interfaces anyway. So the dashboard listens
        # on the pod network and the NetworkPolicy below admits only the operator (and the cluster's pods).
        dashboard-host: "0.0.0.0"
      template:
        metadata:
          labels: # the NetworkPolicy selects the cluster's pods by these two labels
            app.kubernetes.io/name: rllib-encircle
            app.kubernetes.io/instance: encircle-stationary
        spec:
          securityContext:
            runAsNonRoot: true
            runAsUser: 1000
            runAsGroup: 100
            fsGroup: 100 # the run volume writable by the image's user (where the volume supports it)
          containers:
            - name: ray-head
              image: ghcr.io/rllib-encircle/rllib-encircle:0.1.0
              imagePullPolicy: IfNotPresent
              workingDir: /home/ray/rllib-encircle
              securityContext:
                allowPrivilegeEscalation: false
              ports:
                - containerPort: 6379
                  name: gcs-server
                - containerPort: 8265
                  name: dashboard
                - containerPort: 10001
                  name: client
              resources:
                requests:
                  cpu: "2"
                  memory: 8Gi
                limits:
                  cpu: "2"
                  memory: 8Gi
              env:
                # W&B logging (--wandb) runs on the head, next to Tune's driver; the key comes from a
                # Secret, never from this file. optional: without the Secret, --wandb logs offline.
                - name: WANDB_API_KEY
                  valueFrom:
                    secretKeyRef:
                      name: wandb
                      key: api-key
                      optional: true
              volumeMounts:
                - name: runs
                  mountPath: /mnt/runs
                - name: dshm # Ray's object store lives in /dev/shm; the container default (64 MiB) is too small
                  mountPath: /dev/shm
          volumes:
            - name: runs
              persistentVolumeClaim:
                claimName: encircle-runs
            - name: dshm
              emptyDir:
                medium: Memory
                sizeLimit: 2Gi
    workerGroupSpecs:
      - groupName: cpu
        replicas: 2
        minReplicas: 2
        maxReplicas: 2
        rayStartParams:
          num-cpus: "4"
        template:
          metadata:
            labels:
              app.kubernetes.io/name: rllib-encircle
              app.kubernetes.io/instance: encircle-stationary
          spec:
            securityContext:
              runAsNonRoot: true
              runAsUser: 1000
              runAsGroup: 100
              fsGroup: 100
            containers:
              - name: ray-worker
                image: ghcr.io/rllib-encircle/rllib-encircle:0.1.0
                imagePullPolicy: IfNotPresent
                workingDir: /home/ray/rllib-encircle
                securityContext:
                  allowPrivilegeEscalation: false
                resources:
                  requests:
                    cpu: "4"
                    memory: 8Gi
                  limits:
                    cpu: "4"
                    memory: 8Gi
                volumeMounts:
                  - name: runs
                    mountPath: /mnt/runs
                  - name: dshm
                    mountPath: /dev/shm
            volumes:
              - name: runs
                persistentVolumeClaim:
                  claimName: encircle-runs
              - name: dshm
                emptyDir:
                  medium: Memory
                  sizeLimit: 2Gi
---
# The run storage mounted at /mnt/runs on every pod. ReadWriteMany: the head and the workers mount it at
# once. Set storageClassName to your cluster's RWX class if it is not the default one.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: encircle-runs
  labels:
    app.kubernetes.io/name: rllib-encircle
spec:
  accessModes:
    - ReadWriteMany
  resources:
    requests:
      storage: 10Gi
---
# Who may connect to the Ray pods of this job (head and workers, by the labels of their pod templates):
# - the cluster's own pods, on any port: Ray's GCS, raylets, object managers and workers talk on many ports;
# - the KubeRay operator (its Helm chart labels its pod app.kubernetes.io/name: kuberay-operator), to the
#   dashboard port 8265 only, where it reads the job's status (only the head listens there).
# Nothing else: no other pod, no node, no load balancer. If the operator runs with useKubernetesProxy, its
# requests come from the API server instead; allow that source here. To pin the operator's namespace, add
# matchLabels kubernetes.io/metadata.name: NAMESPACE to its namespaceSelector. Egress stays open (W&B).
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: encircle-stationary-ray
  labels:
    app.kubernetes.io/name: rllib-encircle
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: rllib-encircle
      app.kubernetes.io/instance: encircle-stationary
  policyTypes:
    - Ingress
  ingress:
    - from:
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: rllib-encircle
              app.kubernetes.io/instance: encircle-stationary
    - from:
        - namespaceSelector: {}
          podSelector:
            matchLabels:
              app.kubernetes.io/name: kuberay-operator
      ports:
        - protocol: TCP
          port: 8265
