# The panoptic feature field and its training (published settings unless noted).
defaults:
  - hhe@hhe_1: published  # the reconstruction branch
  - hhe@hhe_2: published  # the feature branch (published: the same as HHE_1)
  - _self_

# auto: the fastest that works here (the compiled kernel for CPU inputs, tiny-cuda-nn for CUDA
# inputs, else torch, with a warning); torch: the reference path everywhere; cpp / tcnn: require
# that one. All run one function on one table (checkpoints move between them), and seeded runs of
# cpp and torch score alike within their spread (benchmarks/RESULTS.md).
hash_backend: auto
cube_scale: 1.25  # the scene cube's half side / the largest half extent of cameras and depth
bounds_pixel_stride: 4
# Table III switches (slow_center.enabled is the fourth; teacher/vl=none the fifth)
feature_hhe: true
feature_decoupling: true
instance_feature: true
geo_feat_dim: 15
instance_dim: 8
density_mlp: {width: 128, hidden_layers: 2}
color_mlp: {width: 128, hidden_layers: 2}
semantic_mlp: {width: 512, hidden_layers: 2}  # F_S at the teacher's width (semantic_code_dim null)
# the head of a code (semantic_code_dim set); 128 wide makes a step 14% shorter and cost 0.9 mIoU
# on the dev rooms (benchmarks/RESULTS.md)
semantic_code_mlp: {width: 512, hidden_layers: 2}
instance_mlp: {width: 128, hidden_layers: 2}
# the semantic head renders this many principal coordinates of the scene's teacher features,
# decoded to its width (data_modules.semantic_code); null: the teacher's features themselves
# (published), the default: chosen again on the dev rooms with the described stand-ins, whose
# features carry colour, material, parts and context. A code of 32 keeps a quarter of their
# variance and costs 2.0-5.2 mIoU (three rooms) and 0.05 IoU on names (room-s0); 64 costs mCov
# 3.2-4.6 on four rooms (benchmarks/RESULTS.md)
semantic_code_dim: null
semantic_rendering: deferred  # per_sample (the paper) or deferred (composite, then decode once per ray)
# the same choice for F_I: per_sample (the paper) or deferred (the trunk composited, decoded once
# per ray); deferred with a code head of 128: a step 0.72x the published head's, PQ^scene 2.5 and
# mCov 4.0 lower on the dev rooms (benchmarks/RESULTS.md)
instance_rendering: per_sample
background: 1.0  # white, as published
sampling:
  min_near: 0.05
  warmup_steps: 200  # dense stratified sampling until the occupancy grid has seen the scene
  occupancy_every: 16
  dense_samples: 64
  probes: 256  # grid lookups per ray to place the importance samples
  # the grid's density is capped so that this many occupied cells dim a ray to e^-1: importance
  # samples spread over the first occupied cells (the surface lies somewhere inside them)
  importance_depth_cells: 1.0
  importance_samples: 24
  uniform_samples: 8
  render_importance_samples: 48  # rendering whole views (panels, held-out scores, pvlff-eval)
  render_uniform_samples: 8
  # rendering without gradients (views, held-out scores): the colour head only at samples weighing
  # at least this; on the dev rooms held-out PSNR within 0.003 dB of every sample's, a view 3-29%
  # faster (benchmarks/colour_floor.py, benchmarks/RESULTS.md); null: at every sample, as published
  render_colour_min_weight: 1.0e-4
  feature_samples: null  # the feature heads' samples per ray, those of highest weight (null: all, as published)
occupancy:
  _target_: pvlff.model.occupancy.OccupancyGrid
  resolution: 64
  decay: 0.95
  points_per_cell: 1
  refresh_fraction: 0.25  # cells re-measured per refresh (all decay): a full refresh is a large share of a CPU step
losses:
  weights: {rgb: 1.0, depth: 0.1, semantic: 0.5, contrastive: 0.1}
  min_depth: 0.01
  # each ray's semantic term weighs depth^-power (mean 1 a batch): a teacher sees a surface more
  # sharply from nearby (its cells cover less of it, small objects look larger); 0: every ray
  # alike (published)
  semantic_depth_power: 0.0
  temperature: 0.1
  group_size: ${data.rays.group_size}
slow_center:
  enabled: true
  weight: 0.5
  ema_decay: 0.95
  centre_momentum: 0.9  # running mean of each mask's EMA anchor features
# per-frame corrections of what a capture hands over (src/pvlff/model/camera_refinement.py): for
# poses from a tracker, as nerfstudio's camera optimizer; off for exact poses (the built-in rooms'
# exact sensor, Replica, HyperSim)
camera_opt:
  mode: off  # off, so3xr3 or se3: each frame's pose becomes c2w @ exp(delta), delta in its camera's frame
  # chosen on room-s0 seen by sensor=scannet_like (benchmarks/RESULTS.md, "Sensors as they are"):
  # 1e-3 moved no camera closer in 800 steps (likely, not measured: a frame drawn every ~15 steps
  # takes one noisy step of Adam's size each time); 2e-4 with the prior at 1e-4 brought them from
  # 1.06 cm and 1.05 degrees to 0.95 and 0.70
  lr: 2.0e-4
  # a Gaussian prior on each correction, (|t| / prior_cm)^2 + (|w| / prior_deg)^2; weight 0 (none)
  # brought the cameras to 0.67 cm and 0.51 degrees against 1e-4's 0.95 and 0.70
  prior_weight: 0.0
  prior_cm: 2.0
  prior_deg: 1.0
# off or affine: a per-frame gain and offset of each colour channel (auto exposure and white
# balance; nerfacto's appearance embedding, reduced to what a camera's colour pipeline changes)
appearance:
  mode: off
  lr: 1.0e-3
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 5.0e-3
  betas: [0.9, 0.99]
  eps: 1.0e-15
  weight_decay: 1.0e-6  # MLPs only: the hash tables get none
  fused: true  # one kernel for all parameters instead of one per tensor (benchmarks/RESULTS.md)
feature_lr: null  # the feature heads' (HHE_2, F_S, F_I) learning rate; null: optimizer.lr, as published
scheduler:
  _target_: torch.optim.lr_scheduler.StepLR
  _partial_: true
  step_size: 3000
  gamma: 0.5
