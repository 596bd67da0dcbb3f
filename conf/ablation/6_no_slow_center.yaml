# @package _global_
# Table III, Row 6: feature decoupling without the slow-center loss.
defaults:
  - override /instance_training: published  # the paper's, whatever the experiment
model:
  feature_hhe: true
  feature_decoupling: true
  instance_feature: true
  slow_center:
    enabled: false
