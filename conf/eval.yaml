# pvlff-eval: render, segment and score a trained field.
defaults:
  - paths: default
  - hydra: default
  - data: builtin
  - _self_

task_name: eval
run_dir: ???  # a pvlff-train run folder
