# @package _global_
# Table III, Row 5: as row 3 with text-free appearance features (DINO; random_conv offline).
defaults:
  - override /instance_training: published  # the paper's, whatever the experiment
  - override /teacher/vl: random_conv

model:
  feature_hhe: true
  feature_decoupling: false
  instance_feature: true
