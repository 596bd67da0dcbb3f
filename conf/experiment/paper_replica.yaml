# @package _global_
# The published setting on Replica: half-resolution frames, held out every 4th frame. Set
# data.root, data.scene and the teachers' files, e.g.
# teacher.vl.path=<scene>/features.hdf teacher.instance.checkpoint=sam_vit_h.pth
defaults:
  - paper/published
  - override /data: replica

data:
  reader:
    image_size: [240, 320]
