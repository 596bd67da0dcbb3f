# @package _global_
# The trained run that pvlff-eval, pvlff-query and pvlff-view read, and how they render it.
run_dir: latest  # a pvlff-train run folder, one of its checkpoints (.ckpt), or latest: the run (single run or sweep job) whose training started last
train_dir: ${paths.output_root}/train  # where run_dir=latest looks (runs/* and multiruns/*/*)
checkpoint: last.ckpt  # in <run_dir>/checkpoints, or an absolute path (unused when run_dir is a .ckpt)
views: test  # the views rendered and clustered: test (held out, the default) or train (the views the published code evaluated)
chunk: 2048  # rays (or points) per forward pass; 2048 rays render a view faster than 4096 on 2 cores, with the same output (benchmarks/RESULTS.md)
seed: 0  # of the pixels the instance clusters are fitted on
# held-out cameras refined on their own images (RGB only, the field frozen) before their views are
# rendered (src/pvlff/inference/camera_alignment.py): their poses are as far off as the training ones
align_cameras:
  enabled: auto  # auto: where the run refined its training cameras (model.camera_opt); true; false
  # 50 steps of 512 rays bring room-s0's exact field's cameras from 2.0 cm and 0.70 degrees to 0.27 cm
  # and 0.08 degrees (medians of 6 views; 100 steps of 1024: 0.27 cm, 0.06 degrees, at about 4x the time
  # a step, both measured beside other jobs)
  steps: 50  # per view
  rays: 512  # per step
  lr: 3.0e-3
  final_lr_share: 0.1  # the rate decays to this share of lr over the steps
