# Offline class-agnostic masks: Felzenszwalb at several scales plus depth-edge regions.
_target_: pvlff.teachers.multiscale_segments.MultiScaleSegmenter
name: multiscale
scales: [30, 120, 500]
sigma: 0.5
min_size: 15
depth_step: 0.04  # relative depth jump that separates regions; null: colour only
min_area: 20  # pixels; smaller masks are dropped
max_iou: 0.8  # a mask this similar to a kept one is dropped
