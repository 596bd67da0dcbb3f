# pvlff-generate: render a built-in procedural scene to ${scene_dir}.
defaults:
  - paths: default
  - hydra: default
  - classes: panoptic21
  - scene: room
  - _self_

task_name: generate
seed: 0
scene_dir: ${paths.scenes_dir}/${scene.name}-s${seed}
overwrite: false  # replace a scene folder generated with other settings
progress: true
contact_sheet_views: 4
