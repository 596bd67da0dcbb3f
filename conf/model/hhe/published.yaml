# A hybrid hash encoding (HHE) as published: a multiresolution hash grid concatenated with a
# 2-frequency encoding of the normalised coordinates. Placed twice by conf/model/pvlff.yaml, as
# model.hhe_1 (the reconstruction branch) and model.hhe_2 (the feature branch).
grid:
  _target_: pvlff.model.encoding.HashGridEncoding
  levels: 16
  features_per_level: 2
  log2_table_size: 19
  base_resolution: 16
  finest_resolution: null  # null: the scene cube's side / finest_cell_m (not the published 524,288)
  init_scale: 1.0e-4
  backend: ${model.hash_backend}
frequency:
  _target_: pvlff.model.encoding.FrequencyEncoding
  frequencies: 2
finest_cell_m: 0.02
