# How every dataset's frames are read and batched for training (each conf/data/*.yaml takes it).
frames:  # data_modules/frame_store.py; null: every read decodes the room into memory
  store_dir: ${paths.cache_dir}/frames
  min_mb: 1024  # a room whose decoded frames take at least this much is decoded once into store_dir and read memory-mapped from then on (a Replica sequence at 640x480 is about 4 GB; the built-in room 18 MB)
rays:  # per step: images x groups x group size rays (the published 4 x 32 x 16 = 2048)
  images_per_step: 4
  groups_per_image: 32
  group_size: 16  # anchor, positive, 14 negatives
  # mask_choice and negatives: conf/instance_training/
  containment: 0.95  # a mask contains another that lies this much inside it (outside_containing)
num_workers: 0
# frames a real sensor got wrong, dealt with as a room is opened (data_modules/readers/screening.py):
# NaN, infinite or negative depth reads as missing, frames without depth are named, and a camera
# this far from both its neighbours, which lie closer to each other than to it (a jump off the
# trajectory and back: a tracking failure), leaves training and scoring
screening:
  max_pose_jump_m: 1.5  # the built-in rooms step up to 1.1 m between views; a capture at video rate, centimetres
