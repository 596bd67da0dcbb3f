# A Replica sequence as Semantic-NeRF renders it (see data_modules/readers/replica.py).
defaults:
  - loading@_here_: default  # frames, ray batches, workers
  - _self_

root: ???  # the folder holding the scenes (room_0/, office_0/, ...)
scene: room_0/Sequence_1
reader:
  _target_: data_modules.readers.replica.read_replica
  path: ${data.root}/${data.scene}
  class_map: ${paths.conf_dir}/classes/maps/replica.csv
  classes: ${classes}  # the target class set (classes=panoptic21 or classes=scannet20)
  ignore_classes: [refrigerator, person, otherprop]  # not scored on Replica (18 of the 21 classes)
  hfov_deg: 90
  frame_stride: 1
  image_size: null  # [H, W] of the frames read (null: the renders' 480x640)
  test_every: 4  # the benchmark's held-out frames
