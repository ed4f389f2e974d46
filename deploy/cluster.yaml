# A Ray cluster for rllib-encircle with the Ray cluster launcher (`ray up`), on AWS as an example:
# 1 head (m5.large, 2 vCPU) + 2 workers (m5.xlarge, 4 vCPU each) = 10 CPUs, every node running the
# image built from ./Dockerfile. docs/cluster.md has the commands and the sizing.
#
#   ray up deploy/cluster.yaml
#   ray dashboard deploy/cluster.yaml      # forwards the head's port 8265 to localhost over SSH
#   ray job submit --address http://localhost:8265 --working-dir . -- encircle train ... --storage /mnt/runs
#   ray down deploy/cluster.yaml
#
# Run storage: `--config` runs go through Ray Tune, which writes checkpoints from whichever node runs
# the trial and checks that every node sees the storage folder; a folder on the head alone fails at the
# first checkpoint when the trial lands on a worker. So every node mounts one EFS file system at
# /mnt/efs (initialization_commands), seen as /mnt/runs in the container: create it in the cluster's
# VPC and region, let the nodes' security group reach it on NFS (port 2049), and put its id in place of
# fs-REPLACE_ME below. Runs stay on EFS after `ray down`.
#
# The local `ray` CLI must be the cluster's version: pip install "ray[default]==2.60.1" boto3
# (the image's Ray comes from its base tag, see RAY_TAG in ./Dockerfile).
cluster_name: rllib-encircle

# Fixed size: RLlib asks for all its env runners at once at the start of a run; a cluster that is
# already up places them at once instead of waiting for the autoscaler.
max_workers: 2
upscaling_speed: 1.0
idle_timeout_minutes: 10

docker:
  # IMAGE: replace with wherever you pushed the image (`docker build -t REGISTRY/rllib-encircle:0.1.0 .`).
  # For a private registry, log in on the nodes in initialization_commands.
  image: ghcr.io/rllib-encircle/rllib-encircle:0.1.0
  container_name: ray_container
  pull_before_run: true
  run_options:
    - --ulimit nofile=65536:65536
    # The launcher starts the container as `docker run ... IMAGE bash`; the image's ENTRYPOINT is
    # `encircle`, which would turn that into `encircle bash`. An empty entrypoint runs plain bash.
    - --entrypoint=""
    - -v /mnt/efs:/mnt/runs

provider:
  type: aws
  region: us-west-2
  availability_zone: us-west-2a,us-west-2b
  cache_stopped_nodes: false

auth:
  # The default AMI (an AWS Deep Learning AMI on Ubuntu) has Docker; Ray runs inside the container.
  ssh_user: ubuntu

available_node_types:
  ray.head.default:
    # CPU counts come from the instance type; the driver + learner of a run take one of the head's 2.
    resources: {}
    node_config:
      InstanceType: m5.large
      BlockDeviceMappings:
        - DeviceName: /dev/sda1
          Ebs:
            VolumeSize: 100 # the image (Ray + torch) is several GB
  ray.worker.cpu4:
    min_workers: 2
    max_workers: 2
    resources: {}
    node_config:
      InstanceType: m5.xlarge

head_node_type: ray.head.default

file_mounts: {}
cluster_synced_files: []
file_mounts_sync_continuously: false
rsync_exclude:
  - "**/.git"
  - "**/.venv"
  - "**/runs"
rsync_filter:
  - ".gitignore"

# On each host, before Docker starts: mount the shared run storage, owned by the image's user (1000:100).
initialization_commands:
  - >-
    (command -v mount.nfs4 > /dev/null || (sudo apt-get update && sudo apt-get install -y nfs-common)) &&
    sudo mkdir -p /mnt/efs && (mountpoint -q /mnt/efs || sudo mount -t nfs4
    -o nfsvers=4.1,rsize=1048576,wsize=1048576,hard,timeo=600,retrans=2,noresvport
    fs-REPLACE_ME.efs.us-west-2.amazonaws.com:/ /mnt/efs) && sudo chown 1000:100 /mnt/efs

# Nothing to install: the image has Ray, torch, rllib-encircle and the AWS autoscaler's boto3.
# The empty lists replace the launcher's defaults, which would pip-install Ray and boto3.
setup_commands: []
head_setup_commands: []
worker_setup_commands: []

head_start_ray_commands:
  - ray stop
  # The dashboard (and its Jobs API, which runs code for whoever reaches it) listens on the head's loopback only:
  # `ray dashboard deploy/cluster.yaml` forwards it to your machine over SSH.
  - ulimit -n 65536; ray start --head --port=6379 --object-manager-port=8076 --autoscaling-config=~/ray_bootstrap_config.yaml --dashboard-host=127.0.0.1
worker_start_ray_commands:
  - ray stop
  - ulimit -n 65536; ray start --address=$RAY_HEAD_IP:6379 --object-manager-port=8076
