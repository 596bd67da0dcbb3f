# Class-agnostic masks from colour, depth and surface normals, reading no ground truth (for
# captures without SAM weights): superpixels merged along depth-continuous flat or convex
# borders, nested from parts to objects (see src/pvlff/teachers/rgbd_segments.py).
_target_: pvlff.teachers.rgbd_segments.RgbdSegmenter
name: rgbd
scales: [100, 300, 1000]  # Felzenszwalb scales of the colour superpixels, each merged on its own
sigma: 0.5
min_size: 10  # pixels of the smallest superpixel
depth_step: 0.03  # relative depth jump that breaks a border
depth_regions: 0.04  # relative depth jump around the connected regions also given as masks (multiscale's); null: none
part_angle: 12.0  # degrees: superpixels of one smooth surface (parts)
object_angle: 100.0  # degrees: convex junctions up to this join a part to its object
convex_tolerance: 0.05  # how far below zero LCCP's convexity may fall and still count as convex
min_area: 20  # pixels; smaller masks are dropped
max_iou: 0.8  # a mask this similar to a kept one is dropped
stages: [superpixels, parts, objects]  # which merging stages give masks (each scale's superpixels, smooth surfaces, objects)
# a depth map's holes (a structured-light sensor's missing returns and shadows): fill (the geometry
# reads the nearest measure there; the masks leave the holes out) or keep (every border and region
# they touch is cut); the same on exact depth, which has none
holes: fill
