checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${hydra:runtime.output_dir}/checkpoints
  filename: "step-{step}"
  auto_insert_metric_name: false  # no "=" in file names (Hydra overrides would need quoting)
  every_n_train_steps: 1000
  save_last: true
  save_top_k: -1
