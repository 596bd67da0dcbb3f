# @package _global_
# What the three paper_* experiments share: the published setting (LSeg features and SAM masks,
# both from local files; F_S decoded per sample; one GPU with bf16 autocast), where it differs
# from the defaults (which hold the rest of it: 2048 rays a step as 4 images x 32 groups x 16,
# 20,000 iterations). Each dataset's file adds its reader and size.
defaults:
  - override /teacher/vl: lseg
  - override /teacher/instance: sam
  - override /trainer: gpu

model:
  semantic_rendering: per_sample  # as published; deferred (the default) halves a CPU step's cost
  sampling:
    render_colour_min_weight: null  # views' colour at every sample, as published
