# A HyperSim scene, all its cameras (see data_modules/readers/hypersim.py).
defaults:
  - loading@_here_: default  # frames, ray batches, workers
  - _self_

root: ???  # the folder holding the scenes (ai_001_001/, ...)
scene: ai_001_001
reader:
  _target_: data_modules.readers.hypersim.read_hypersim
  path: ${data.root}/${data.scene}
  class_map: ${paths.conf_dir}/classes/maps/nyu40.csv  # HyperSim labels are NYU40 ids
  classes: ${classes}
  colour: preview  # preview (the tone-mapped JPEGs) or hdr (HyperSim's tone map of the HDR files)
  hfov_deg: 60  # HyperSim's standard camera: the nominal pinhole, the camera of scenes camera_parameters does not list
  camera_parameters: ${data.root}/metadata_camera_parameters.csv  # ml-hypersim's per-scene cameras (tilt-shift ones too)
  frame_stride: 1
  image_size: null  # [H, W] of the frames read (null: the renders' 768x1024)
  test_every: 6  # the benchmark's held-out frames
