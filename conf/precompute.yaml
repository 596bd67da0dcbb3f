# pvlff-precompute: run the 2D teachers over a scene and cache their outputs.
defaults:
  - paths: default
  - hydra: default
  - data: builtin
  - classes: panoptic21  # the target class set of real datasets' readers
  - teacher/vl: realistic_lseg  # the LSeg stand-in that errs as CLIP-family models do (scenes with GT); simulated_lseg: the clean one; openclip, lseg: real
  - teacher/instance: realistic_sam  # the SAM stand-in that errs as SAM does (scenes with GT); simulated_sam: the clean one; multiscale needs no GT; sam is the real one
  - _self_

task_name: precompute
cache_root: ${paths.cache_dir}
# the semantic teacher's entry kept as this many codes a pixel (its principal coordinates, decoded
# on reading: data_modules.semantic_code), a k/C share of the disk; null: its features in full
vl_cache_code_dim: null
progress: true
preview_frames: 4  # frames shown in each entry's preview.png
