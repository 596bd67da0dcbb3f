# A STAND-IN for SAM's automatic masks on built-in rooms, cut by the image: it finds the objects
# SAM finds, but every outline is a union of the view's colour-and-depth superpixels, leaks follow
# colour across a border wherever it is, parts follow the object's parts and sub-parts its texture,
# with SAM's granularities per object and view (see src/pvlff/teachers/image_sam.py; calibrated on
# the dev rooms by benchmarks/stand_in_teachers.py).
_target_: pvlff.teachers.image_sam.ImageSam
name: image_sam
seed: 0
camera_cell: 1.0  # metres: views whose cameras share a cube of this side share every decision on an object
segment_scale: 150  # Felzenszwalb scale of the superpixels every outline is made of
subpart_scale: 40  # the finer superpixels that make sub-parts and texture masks
sigma: 0.5
min_size: 10  # pixels of the smallest superpixel
depth_weight: 3.0  # a relative depth jump of 1/3 weighs as a full colour step
take_share: 0.5  # a superpixel joins a mask when at least this share of it lies on the object
miss_probability: 0.2  # an object SAM does not find in a view
small_area: 60  # pixels: objects smaller than this in a view are small
small_miss_probability: 0.4  # a small object missed
granularity: [0.25, 0.2, 0.4, 0.15]  # per object and view: whole; whole and parts; parts alone; whole, parts and sub-parts
leak_probability: 0.5  # a whole mask spreading into touching superpixels of its colour
leak_contrast: 0.12  # largest per-channel colour difference (RGB in [0, 1]) of a leak
depth_step: 0.05  # relative depth jump that stops a leak
merge_probability: 0.1  # two touching objects also given as one mask
texture_probability: 0.15  # a fine superpixel given as a mask of its own (textures, shadows, clutter)
min_area: 20  # pixels: at most this many are dropped (published: 100 at SAM's full resolution, 16x the pixels of 160x120)
max_iou: 0.8  # a mask this similar to a kept one is dropped, as published
