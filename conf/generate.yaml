# pvlff-generate: render a built-in procedural scene to ${scene_dir}.
defaults:
  - paths: default
  - hydra: default
  - classes: panoptic21
  - scene: room
  - _self_  # before the sensor, whose files add to the exact sensor below
  - sensor: exact  # what the capture hands over: exact, structured_light, pose_noise, exposure_drift, scannet_like

task_name: generate
seed: 0
scene_dir: ${paths.scenes_dir}/${scene.name}-s${seed}${sensor.suffix}
overwrite: false  # replace a scene folder generated with other settings
nerfstudio_dir: null  # also write the scene there in nerfstudio's format (transforms.json; read back with data=nerfstudio)
progress: true
contact_sheet_views: 4
# The exact sensor (conf/sensor/exact.yaml); each file of the group sets what it changes
sensor:
  suffix: ""  # after the room's folder name and the scene's name (one folder per sensor of a room)
  depth: null  # structured_light
  pose: null  # pose_noise
  exposure: null  # exposure_drift
