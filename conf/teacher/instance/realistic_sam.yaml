# A STAND-IN for SAM's automatic masks on scenes with ground truth, erring as SAM does on real
# rooms: granularity per object and view, misses of small things, leaks across low-contrast
# borders, holes, merges that replace the objects' own masks, masks on stuff, textures and clutter,
# fragments across borders; errors repeat in views from nearby (see
# src/pvlff/teachers/realistic_sam.py; calibrated on the dev rooms by benchmarks/stand_in_teachers.py).
_target_: pvlff.teachers.realistic_sam.RealisticSam
name: realistic_sam
seed: 0
camera_cell: 1.0  # metres: views whose cameras share a cube of this side share every decision on an object
miss_probability: 0.1  # an object SAM does not find in a view
small_area: 60  # pixels: objects smaller than this in a view are small
small_miss_probability: 0.4  # a small object missed
parts_probability: 0.5  # an object given as its parts (colour regions inside it) in a view
parts_only_probability: 0.5  # of those, without the whole object's mask
part_scale: 300  # Felzenszwalb scale of the colour regions that make an object's parts
part_min_area: 20  # pixels of the smallest colour region
leak_probability: 0.3  # a whole-object mask leaking into low-contrast touching neighbours
leak_contrast: 0.12  # largest per-channel difference of two objects' mean colours (RGB in [0, 1]) for a low-contrast border
leak_pixels: 4  # how far a leak reaches into the neighbour
hole_probability: 0.2  # a whole-object mask with holes (regions fixed to the surface)
hole_scale: 0.15  # metres: size of the holes
merge_probability: 0.15  # two touching things given as one mask, replacing both
region_scale: 100  # Felzenszwalb scale of the regions that make stuff, texture and fragment masks
region_probability: 0.25  # a colour region on stuff or clutter given as a mask
fragment_probability: 0.1  # a colour region straddling objects given as a mask
jitter_pixels: 1  # boundaries grown or shrunk by up to this many pixels
min_area: 20  # pixels: at most this many are dropped (published: 100 at SAM's full resolution, 16x the pixels of 160x120)
max_iou: 0.8  # a mask this similar to a kept one is dropped, as published
