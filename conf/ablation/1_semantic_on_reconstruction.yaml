# @package _global_
# Table III, Row 1: the baseline - a semantic head on the reconstruction branch, nothing else.
defaults:
  - override /instance_training: published  # the paper's, whatever the experiment
model:
  feature_hhe: false
  feature_decoupling: false
  instance_feature: false
  slow_center:
    enabled: false
