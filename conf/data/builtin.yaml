# A built-in procedural scene, as written by pvlff-generate (scene name = <scene.name>-s<seed>).
defaults:
  - loading@_here_: default  # frames, ray batches, workers
  - _self_

scene: room-s0
reader:
  _target_: data_modules.readers.builtin.read_scene
  path: ${paths.scenes_dir}/${data.scene}
