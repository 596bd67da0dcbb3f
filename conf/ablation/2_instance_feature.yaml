# @package _global_
# Table III, Row 2: + instance feature, both heads on the reconstruction branch.
defaults:
  - override /instance_training: published  # the paper's, whatever the experiment
model:
  feature_hhe: false
  feature_decoupling: false
  instance_feature: true
