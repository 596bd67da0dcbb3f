# pvlff-precompute: run the 2D teachers over a scene and cache their outputs.
defaults:
  - paths: default
  - hydra: default
  - data: builtin
  - classes: panoptic21  # the target class set of real datasets' readers
  - teacher/vl: simulated_lseg
  - teacher/instance: simulated_sam  # the SAM stand-in (scenes with GT); multiscale needs none, sam is the real one
  - _self_

task_name: precompute
cache_root: ${paths.cache_dir}
progress: true
preview_frames: 4  # frames shown in each entry's preview.png
