# pvlff-view: a web viewer of a trained field's map, on this machine only by default:
#   pvlff-view            then open http://127.0.0.1:8080
# The scene's points coloured by RGB, class, instance or a typed phrase's relevancy (pvlff-query's
# relevancy settings), a click picks the instance under the cursor, a slider sets the level.
defaults:
  - paths: default
  - hydra: default
  - trained_run: default
  - instances: hdbscan  # the clusters pvlff-eval saved beside the checkpoint are reused when they match
  - relevancy: default
  - _self_

task_name: view
points_voxel_m: 0.02  # scenes without a labelled point cloud: their depth fused at this voxel size
host: 127.0.0.1  # loopback only unless allow_remote=true
port: 8080
allow_remote: false
max_points: 200000  # a random subset of the scene's points beyond this (the browser draws every point sent)
point_size: 0.02  # metres
pick_radius_m: 0.03  # a click picks the nearest point within this distance of its ray
camera:  # where a browser's first view is: looking at the middle of the points, from
  up: [0, 0, 1]  # the scene's up (the built-in scenes and Replica: +z)
  offset: [-0.3, -0.35, 0.2]  # the middle plus this times the points' extent: inside a room, below its ceiling
  frame_matches: true  # a typed phrase turns the camera to frame the points it matched
  frame_margin: 1.4  # the matched points' extent fills the view this many times over
serve_seconds: null  # null: until Ctrl-C
