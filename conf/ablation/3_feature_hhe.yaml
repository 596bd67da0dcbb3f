# @package _global_
# Table III, Row 3: + a feature HHE shared by both heads.
defaults:
  - override /instance_training: published  # the paper's, whatever the experiment
model:
  feature_hhe: true
  feature_decoupling: false
  instance_feature: true
