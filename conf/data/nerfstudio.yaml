# A posed capture in nerfstudio's format: transforms.json, as ns-process-data writes it
# (see data_modules/readers/nerfstudio.py).
defaults:
  - loading@_here_: default  # frames, ray batches, workers
  - _self_

root: ???  # the capture's folder (holding transforms.json), or the json file itself
scene: ${data.root}  # the capture as pvlff-table names its rows (the Scene takes its name from the file or the folder)
reader:
  _target_: data_modules.readers.nerfstudio.read_nerfstudio
  path: ${data.root}  # the classes of a labelled capture are its own (pvlff.classes); one without trains, queries and views, unscored
  depth_unit_scale_factor: 1.0e-3  # nerfstudio's: 16-bit depth PNGs in millimetres
  metres_per_unit: null  # the poses' unit in metres; null: metres with depth (nerfstudio's assumption), unknown without (a warning)
  frame_stride: 1
  image_size: null  # [H, W] of the frames read (null: the first image's)
  test_every: 8  # every k-th frame held out (a capture written by pvlff-generate keeps its own split)
