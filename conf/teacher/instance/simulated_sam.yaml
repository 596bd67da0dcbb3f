# The CLEAN SAM stand-in on scenes with ground truth (its whole-object masks are the GT objects): whole objects and their parts, nested, with
# SAM's imperfections (see src/pvlff/teachers/simulated_sam.py). Offline, no model.
_target_: pvlff.teachers.simulated_sam.SimulatedSam
name: simulated_sam
seed: 0
part_scale: 300  # Felzenszwalb scale of the colour regions that make an object's parts
part_min_area: 20  # pixels of the smallest colour region
parts_probability: 0.5  # views that show parts as well as whole objects (granularity varies by view)
miss_probability: 0.1  # whole objects SAM does not find in a view
merge_probability: 0.1  # pairs of touching objects also given as one mask
jitter_pixels: 1  # boundaries grown or shrunk by up to this many pixels
min_area: 20  # pixels: at most this many are dropped (published: 100 at SAM's full resolution, 16x the pixels of 160x120)
max_iou: 0.8  # a mask this similar to a kept one is dropped, as published
