hydra:
  run:
    dir: /work/runs/figure4
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  launcher:
    _target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params: null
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
  mode: RUN
  searchpath: []
  callbacks: {}
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.run.dir=/work/runs/figure4
    - hydra.mode=RUN
    task:
    - methods=[fcvp,vision_only,vision_random,force_only,multimodal,force_residual,multimodal_safe_rl,fcvp_oracle]
    - +variants.fcvp_h3={method:fcvp,force_model_path:results/force_model_h3_cpu/force_model.pt}
    - +variants.fcvp_delta={method:fcvp,force_model_path:results/force_model_delta_cpu/force_model.pt}
    - +method_options.fcvp_oracle.num_candidates=3
    - seeds=[0,1,2]
    - checkpoints.force_model=[results/fcvp_cpu/force_model/force_model.pt,results/fcvp_cpu/force_model_s1/force_model.pt,results/fcvp_cpu/force_model_s2/force_model.pt]
    - checkpoints.multimodal_safe_rl=[results/heads_cpu/multimodal_safe_rl/s0/policy.pt,results/heads_cpu/multimodal_safe_rl/s1/policy.pt,results/heads_cpu/multimodal_safe_rl/s2/policy.pt]
    - +checkpoints.multimodal_safe_rl_16k=[results/heads_cpu/multimodal_safe_rl/s0/snapshots/frames_16000.pt,results/heads_cpu/multimodal_safe_rl/s1/snapshots/frames_16000.pt,results/heads_cpu/multimodal_safe_rl/s2/snapshots/frames_16000.pt]
    - +variants.multimodal_safe_rl_16k={method:multimodal_safe_rl,parts:{checkpoint_path:multimodal_safe_rl_16k}}
    - +variants.fcvp_over_safe_rl={method:fcvp,parts:{proposal_path:multimodal_safe_rl}}
    - +variants.fcvp_ee={method:fcvp,tau:3.8008,parts:{force_model_path:force_model_ee}}
    - +checkpoints.force_model_ee=results/force_model_ee_cpu/force_model.pt
    - progress=false
    - resume=true
  job:
    name: figure
    chdir: null
    override_dirname: +checkpoints.force_model_ee=results/force_model_ee_cpu/force_model.pt,+checkpoints.multimodal_safe_rl_16k=[results/heads_cpu/multimodal_safe_rl/s0/snapshots/frames_16000.pt,results/heads_cpu/multimodal_safe_rl/s1/snapshots/frames_16000.pt,results/heads_cpu/multimodal_safe_rl/s2/snapshots/frames_16000.pt],+method_options.fcvp_oracle.num_candidates=3,+variants.fcvp_delta={method:fcvp,force_model_path:results/force_model_delta_cpu/force_model.pt},+variants.fcvp_ee={method:fcvp,tau:3.8008,parts:{force_model_path:force_model_ee}},+variants.fcvp_h3={method:fcvp,force_model_path:results/force_model_h3_cpu/force_model.pt},+variants.fcvp_over_safe_rl={method:fcvp,parts:{proposal_path:multimodal_safe_rl}},+variants.multimodal_safe_rl_16k={method:multimodal_safe_rl,parts:{checkpoint_path:multimodal_safe_rl_16k}},checkpoints.force_model=[results/fcvp_cpu/force_model/force_model.pt,results/fcvp_cpu/force_model_s1/force_model.pt,results/fcvp_cpu/force_model_s2/force_model.pt],checkpoints.multimodal_safe_rl=[results/heads_cpu/multimodal_safe_rl/s0/policy.pt,results/heads_cpu/multimodal_safe_rl/s1/policy.pt,results/heads_cpu/multimodal_safe_rl/s2/policy.pt],methods=[fcvp,vision_only,vision_random,force_only,multimodal,force_residual,multimodal_safe_rl,fcvp_oracle],progress=false,resume=true,seeds=[0,1,2]
    id: ???
    num: ???
    config_name: figure
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/wfig
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: fcvp_rl.configs
      schema: pkg
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: /work/runs/figure4
    choices:
      scale: cpu
      env: sim_b
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: basic
      hydra/output: default
  verbose: false
