# A procedural room of the 21-class panoptic set (see data_modules/procedural).
name: room
num_views: 80
test_every: 4  # views 0, 4, 8, ... are held out, as on Replica
image:
  width: 160
  height: 120
  hfov_deg: 90.0
room:
  size: [8.0, 6.5, 2.7]  # X, Y, Z in metres
  wall_thickness: 0.1
# How many of each object; placed in this order (wall-mounted and large first).
counts:
  door: 1
  window: 2
  bed: 2
  sofa: 2
  counter: 1
  cabinet: 2
  shelves: 1
  refrigerator: 0
  toilet: 2
  sink: 2
  television: 2
  table: 2
  chair: 4
  lamp: 2
  bag: 3
  void: 3  # unlabelled clutter (GT class void)
placement:
  mode:  # wall: back against a wall; free: anywhere; table: at a table's side, else free;
    #       beside: side by side with the last of its class, `gap` apart (touching at gap 0), else free
    door: wall
    window: wall
    bed: wall
    sofa: wall_or_free
    counter: wall
    cabinet: wall
    shelves: wall
    refrigerator: wall
    toilet: wall
    sink: wall
    television: wall_or_free
    table: free
    chair: table
    lamp: free
    bag: free
    void: free
  keep_clear:  # metres kept free in front of an object
    door: 0.9
  gap: 0.08  # minimum distance between footprints
  wall_gap: 0.01
  corner_clearance: 0.05
  max_tries: 400
lighting:
  positions: [[0.3, 0.3, 0.92], [0.72, 0.65, 0.92], [0.5, 0.85, 0.6]]  # fractions of the room size
  intensities: [1.1, 0.9, 0.5]
render:
  ambient: 0.22
  falloff: 0.08  # irradiance / (1 + falloff * distance^2)
  shadows: true
  shadow_offset: 1.0e-4
  texture_samples: 3  # per axis: textures averaged over a 3 x 3 grid in each pixel's footprint (1: point sampled)
  gamma: 2.2
trajectory:
  eye_height: [1.0, 1.8]
  pitch_deg: [-50.0, 15.0]
  clearance: 0.35  # metres from any surface
  view_distance: [1.5, 3.0]  # metres from a keyframe's object towards the room centre
  lateral_jitter: 0.5
  target_jitter: 0.15
  views_per_segment: 6
  min_visible_objects: 3
  min_object_fraction: 0.005
  check_downscale: 4
  max_tries: 300
points:
  voxel_size: 0.03  # one labelled surface point per 3 cm voxel
