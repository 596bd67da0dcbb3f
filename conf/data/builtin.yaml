# A built-in procedural scene, as written by pvlff-generate (scene name = <scene.name>-s<seed>).
scene: room-s0
reader:
  _target_: data_modules.readers.builtin.read_scene
  path: ${paths.scenes_dir}/${data.scene}
rays:  # per step: images x groups x group size rays (the published 4 x 32 x 16 = 2048)
  images_per_step: 4
  groups_per_image: 32
  group_size: 16  # anchor, positive, 14 negatives
  # mask_choice and negatives: conf/instance_training/
  containment: 0.95  # a mask contains another that lies this much inside it (outside_containing)
num_workers: 0
