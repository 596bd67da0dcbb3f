# needs the `wandb` extra; offline unless logger.wandb.offline=false (then `wandb login` first)
wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  save_dir: ${hydra:runtime.output_dir}
  project: pvlff
  entity: null
  name: ${task_name}
  group: null
  tags: []
  offline: true
  log_model: false
