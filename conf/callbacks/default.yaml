checkpoint:
  _target_: pvlff.training.callbacks.StepCheckpoint  # Lightning's ModelCheckpoint, plus the last step
  dirpath: ${hydra:runtime.output_dir}/checkpoints
  filename: "step-{step}"
  auto_insert_metric_name: false  # no "=" in file names (Hydra overrides would need quoting)
  every_n_train_steps: 1000
  every_minutes: 2  # last.ckpt at least this often (a kill loses at most this much training); null: steps only
  save_last: true
  enable_version_counter: false  # one last.ckpt, moved by the time-bounded saves and the steps' alike (Lightning would write last-v1.ckpt beside one it did not write itself)
  save_top_k: -1
panel:  # a held-out view rendered as a panel (PNG, loggers) and its PSNR as val/psnr
  _target_: pvlff.training.callbacks.HeldOutPanel
  view: 0  # index into the scene's test split
  every_n_steps: 500
  dirpath: ${hydra:runtime.output_dir}/panels
  chunk: ${chunk}
throughput:  # train/step_ms (median of each logging interval) and train/peak_memory_mb
  _target_: pvlff.training.callbacks.Throughput
camera_alignment:  # a run that refines its cameras (model.camera_opt): every every_n_steps steps, each training camera aligned to its own image with the field frozen (src/pvlff/training/callbacks.py)
  _target_: pvlff.training.callbacks.CameraAlignment
  every_n_steps: null  # null: never, the joint steps alone
  steps: 10  # per camera and alignment
  rays: 512
  lr: 3.0e-3
  final_lr_share: 0.3
preemption:  # on these signals (a cluster's preemption or time-limit notice): finish the step, save last.ckpt, exit non-zero; under submitit its own signal too (save, then submitit requeues)
  _target_: pvlff.training.preemption.Preemption
  signals: [SIGTERM, SIGUSR1]
random_state:  # torch's generators in every checkpoint: a resumed run ends as the uninterrupted one would
  _target_: pvlff.training.random_state.RandomState
