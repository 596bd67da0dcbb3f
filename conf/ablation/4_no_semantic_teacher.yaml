# @package _global_
# Table III, Row 4: as row 3, no semantic teacher (instance features only).
defaults:
  - override /instance_training: published  # the paper's, whatever the experiment
model:
  feature_hhe: true
  feature_decoupling: false
  instance_feature: true
teacher:
  vl: null
