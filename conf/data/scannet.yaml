# A ScanNet scan as exported from its .sens file (see data_modules/readers/scannet.py).
defaults:
  - loading@_here_: default  # frames, ray batches, workers
  - _self_

root: ???  # the folder holding scans/ and scannetv2-labels.combined.tsv
scene: scene0000_00
reader:
  _target_: data_modules.readers.scannet.read_scannet
  path: ${data.root}/scans/${data.scene}
  label_tsv: ${data.root}/scannetv2-labels.combined.tsv
  class_map: ${paths.conf_dir}/classes/maps/nyu40.csv
  classes: ${classes}  # the target class set (classes=panoptic21 or classes=scannet20)
  frame_stride: 1
  image_size: [480, 640]  # [H, W] of the frames read (null: colour's own 968x1296)
  test_every: 5  # the benchmark's held-out frames
