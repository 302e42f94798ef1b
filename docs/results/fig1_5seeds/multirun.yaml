hydra:
  run:
    dir: runs/${env.name}/k${action_dim}/${algo.name}/seed${seed}
  sweep:
    dir: sweeps/fig1_5seeds
    subdir: ${env.name}/k${action_dim}/${algo.name}/seed${seed}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 2
    backend: null
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      seed: range(0,30)
      action_dim: 36,100,256
      algo: ddpg,ddpg_sep,ddpg_ad
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks: {}
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.launcher.n_jobs=2
    - hydra.sweep.dir=sweeps/fig1_5seeds
    - hydra.mode=MULTIRUN
    task:
    - +experiment=fig1
    - seed=range(0,5)
    - logger=csv
    - train.progress=false
  job:
    name: run
    chdir: null
    override_dirname: +experiment=fig1,logger=csv,seed=range(0,5),train.progress=false
    id: ???
    num: ???
    config_name: config
    env_set:
      WANDB_JOB_TYPE: fig1
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/fig1src
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/fig1src/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      experiment: fig1
      logger: csv
      algo: ddpg_ad
      env: pde_model
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: local
      hydra/output: default
  verbose: false
env:
  name: pde_model
  grid_size: null
  diffusivity: 0.1
  dt: 0.05
  horizon: 50
  action_cost: 0.01
  num_bumps: 3
  bump_amplitude: 1.0
  bump_width_min: 0.1
  bump_width_max: 0.2
  bump_margin: 0.2
  adapter: partition
  adapter_sigma: null
  solver_method: exponential
algo:
  name: ddpg_ad
  actor_lr: 0.0001
  critic_lr: 0.001
  gamma: 0.99
  tau: 0.001
  batch_size: 64
  buffer_size: 1000000
  updates_per_step: 1.0
  warmup_episodes: 1
  noise:
    kind: gaussian
    sigma_init: 0.5
    sigma_end: 0.05
    anneal_episodes: 50
    ou_theta: 0.15
    ou_dt: 0.01
  descriptor_features: raw
  fourier_freqs: 4
logger:
  name: csv
action_dim: 36
seed: 0
device: cpu
num_threads: 1
model:
  encoder: auto
  hidden: 128
  encoder_layers: 2
  head_hidden: 32
train:
  episodes: 200
  num_envs: 1
  eval_every: 10
  eval_episodes: 5
  eval_seed: 1000003
  checkpoint_every: 1
  progress: false
