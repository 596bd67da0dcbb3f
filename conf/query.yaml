# pvlff-query: ask a trained field where phrases apply: relevancy pictures of chosen views, the 3D
# points that match (PLY) and the instances that match (JSON), e.g.
#   pvlff-query 'phrases=[sofa,"a place to sleep"]'
defaults:
  - paths: default
  - hydra: default
  - trained_run: default
  - instances: hdbscan  # the clusters pvlff-eval saved beside the checkpoint are reused when they match
  - relevancy: default
  - _self_

task_name: query
output_dir: ${hydra:runtime.output_dir}
phrases: ???  # what to look for, e.g. phrases='[sofa,"the rug"]'
max_phrases: 32  # more are refused: each costs a relevancy picture per view
pictures:
  frames: []  # frame ids to picture (as the scene names them); empty: per phrase, the `count` of `views` that see most of its matching points (the views are also those clustered, as pvlff-eval)
  count: 3  # 0: no pictures
  depth_tolerance_m: 0.05  # a point is seen by a view where it lies this close to the view's depth
match:
  level: auto  # auto: per phrase, the hierarchy level whose segments best cover the matching points; or a level (0: the leaves)
  min_share: 0.5  # an instance matches where at least this share of its points match
points_voxel_m: 0.02  # scenes without a labelled point cloud: their depth fused at this voxel size
