# pvlff-train: fit the panoptic feature field to a scene.
defaults:
  - paths: default
  - hydra: default
  - data: builtin
  - trainer: default
  - logger: csv  # several at once: logger=[csv,tensorboard,wandb]
  - _self_

task_name: train
seed: 0
