# pvlff-train: fit the panoptic feature field to a scene.
defaults:
  - paths: default
  - hydra: default
  - data: builtin
  - classes: panoptic21  # the target class set of real datasets' readers
  - teacher/vl: described_lseg  # the LSeg stand-in made of what a view shows (rooms that describe themselves); realistic_lseg: the previous one, built from the prompts; simulated_lseg: the clean one; openclip, lseg: real
  - teacher/instance: image_sam  # the SAM stand-in whose masks the image cuts (scenes with GT objects); realistic_sam: the previous one, cut at GT borders; simulated_sam: the clean one; multiscale needs no GT; sam is the real one
  - model: pvlff
  - instance_training: published  # or pvlff: this project's (builtin_cpu)
  - trainer: default
  - callbacks: default
  - logger: csv  # several at once: logger=[csv,tensorboard,wandb]
  - _self_
  - experiment: null
  - ablation: null  # a row of the paper's Table III (conf/ablation/), on top of the experiment

task_name: train
seed: 0
cache_root: ${paths.cache_dir}
# the semantic teacher's entry kept as this many codes a pixel (its principal coordinates, decoded
# on reading: data_modules.semantic_code), a k/C share of the disk; null: its features in full
vl_cache_code_dim: null
ckpt_path: null  # a checkpoint to resume from (same schedule and step count)
resume: true  # a run folder that holds this run already (same settings): finished there -> skipped, interrupted -> resumed from its last.ckpt; a killed sweep started again with the same hydra.sweep.dir does what is left. false: train from scratch
teacher_caches:  # teacher entries the run reads that cache_root lacks
  compute_missing: true  # computed first, as pvlff-precompute does (atomic; of two jobs that need one entry, one computes and the other waits and reuses it); false: an error naming the entry
  progress: true
  preview_frames: 4  # frames shown in a computed entry's preview.png (precompute.yaml's preview_frames)
chunk: 2048  # rays per forward pass where whole views are rendered (held-out scores, panels), as pvlff-eval's chunk
# the held-out scores at the end of training over at most this many test views, evenly spaced; a
# Replica sequence holds 225, about an hour at 640x480 on 2 cores by a 480x320 view's 9.6 s (an estimate, benchmarks/RESULTS.md); null: every one
heldout_views: null
evaluate_after: false  # true: run pvlff-eval on this run when training ends (into <run>/eval/), with the eval settings of when it started (a wrong one fails before the first step)
eval_overrides: []  # pvlff-eval settings for that, e.g. "eval_overrides=['panels=false','instances.sample=10000']"
