# pvlff-precompute: run the 2D teachers over a scene and cache their outputs.
defaults:
  - paths: default
  - hydra: default
  - data: builtin
  - _self_

task_name: precompute
