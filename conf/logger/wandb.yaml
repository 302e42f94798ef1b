# wandb: files in <run dir>/wandb; offline needs no network (`wandb sync <run dir>/wandb/...`
# uploads later); logger.mode=online logs live. WANDB_MODE=disabled in the environment wins.
name: wandb
project: pdrl
group: ${env.name}-k${action_dim}-${algo.name}   # dashboard: seed mean +- s.e. per group
mode: offline           # offline | online | disabled
entity: null
job_type: null          # null: $WANDB_JOB_TYPE (sweeps set it via hydra.job.env_set), else wandb's
tags: []
