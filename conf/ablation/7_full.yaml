# @package _global_
# Table III, Row 7: the full model (feature HHE, decoupling, instance feature, slow center).
defaults:
  - override /instance_training: published  # the paper's, whatever the experiment
model:
  feature_hhe: true
  feature_decoupling: true
  instance_feature: true
  slow_center:
    enabled: true
