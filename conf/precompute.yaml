# pvlff-precompute: run the 2D teachers over a scene and cache their outputs.
defaults:
  - paths: default
  - hydra: default
  - data: builtin
  - classes: panoptic21  # the target class set of real datasets' readers
  - teacher/vl: described_lseg  # the LSeg stand-in made of what a view shows (rooms that describe themselves); realistic_lseg: the previous one, built from the prompts; simulated_lseg: the clean one; openclip, lseg: real
  - teacher/instance: image_sam  # the SAM stand-in whose masks the image cuts (scenes with GT objects); realistic_sam: the previous one, cut at GT borders; simulated_sam: the clean one; multiscale needs no GT; sam is the real one
  - _self_

task_name: precompute
cache_root: ${paths.cache_dir}
# the semantic teacher's entry kept as this many codes a pixel (its principal coordinates, decoded
# on reading: data_modules.semantic_code), a k/C share of the disk; null: its features in full
vl_cache_code_dim: null
progress: true
preview_frames: 4  # frames shown in each entry's preview.png
