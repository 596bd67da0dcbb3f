# @package _global_
# The built-in scene on a 2-core CPU: fewer rays and samples, smaller tables, a finest cell
# matched to 160x120 pixels (about 4 cm at 3 m), instant-ngp's small MLPs and learning rate, a
# schedule fitted to the shorter run (benchmarks/RESULTS.md, "The field within 10 minutes").
defaults:
  - override /model/hhe@model.hhe_1: builtin_cpu
  - override /model/hhe@model.hhe_2: builtin_cpu  # instance features need no texture detail either
  - override /instance_training: pvlff

data:
  rays:
    groups_per_image: 16  # 1024 rays a step
model:
  # instant-ngp's sizes and rate: cheaper steps, and the reconstruction converges within the
  # CPU budget (screening runs in benchmarks/RESULTS.md)
  density_mlp: {width: 64, hidden_layers: 1}
  color_mlp: {width: 64}
  optimizer:
    lr: 1.0e-2
  feature_lr: 5.0e-3  # the feature heads keep the published rate, which scored higher mIoU than 1e-2
  sampling:
    warmup_steps: 100
    dense_samples: 32
    importance_samples: 16
    uniform_samples: 4
    feature_samples: 8
  scheduler:
    step_size: 800
trainer:
  max_steps: 2400
  log_every_n_steps: 25
callbacks:
  checkpoint:
    every_n_train_steps: 500
