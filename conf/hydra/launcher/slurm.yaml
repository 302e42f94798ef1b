# SLURM cluster: one array job per run, through submitit. Every key is overridable, e.g.
#   python -m pdrl.run -m +experiment=fig2 hydra/launcher=slurm \
#     hydra.launcher.partition=gpu hydra.launcher.gpus_per_node=1 device=cuda
# Logs and pickles go to <sweep dir>/.submitit/<job id>/.
defaults:
  - submitit_slurm

partition: null          # your cluster's partition; null = the cluster default
account: null
qos: null
timeout_min: 240         # wall-clock limit per run, minutes
cpus_per_task: 2
gpus_per_node: 0         # 1 together with device=cuda for GPU runs
mem_gb: 8
nodes: 1
tasks_per_node: 1
array_parallelism: 256   # runs allowed to be in flight at once
max_num_timeout: 3       # requeues after a timeout; the run resumes from checkpoint.pt
setup: []                # shell lines run before the job, e.g. ["module load cuda"]
