# @package _global_
# The published setting on HyperSim: half-resolution frames, LSeg features and SAM masks
# (both from local files), 2048 rays a step (4 images x 32 groups x 16), 20,000 iterations on
# one GPU with bf16 autocast; held out every 6th frame. Set data.root, data.scene and the
# teachers' files, e.g. teacher.vl.path=<scene>/features.hdf teacher.instance.checkpoint=sam_vit_h.pth
defaults:
  - override /data: hypersim
  - override /teacher/vl: lseg
  - override /teacher/instance: sam
  - override /trainer: gpu

data:
  reader:
    image_size: [384, 512]
  rays:
    images_per_step: 4
    groups_per_image: 32
    group_size: 16
model:
  # at a fixed step count per_sample scores higher (benchmarks/RESULTS.md: +2.7 mIoU at 800 steps);
  # deferred, the default, costs half as much a step and suits a budget of minutes on a CPU
  semantic_rendering: per_sample
trainer:
  max_steps: 20000
