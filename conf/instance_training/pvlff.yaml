# @package _global_
# How the instance field learns here, beyond the paper (benchmarks/RESULTS.md, "Instances that
# hold"); the keys are explained in published.yaml.
model:
  instance_density_gradient: false  # the contrastive loss cannot bend the geometry (PSNR 27.7 -> 28.4 dB, mIoU 82.9 -> 89.6)
  losses:
    contrastive_anchors_only: false  # every ray of a group learns F_I (mCov 68.5 -> 75.5)
data:
  rays:
    mask_choice: area
    negatives: outside
