# The HHE sized for the built-in scene on a 2-core CPU: 8 levels x 4 features give the same
# 32-d grid output as 16 x 2 in fewer, wider lookups; a 2^16 table; a finest cell matched to
# 160x120 pixels (about 4 cm at 3 m). Measurements: benchmarks/RESULTS.md.
defaults:
  - published
  - _self_

grid:
  levels: 8
  features_per_level: 4
  log2_table_size: 16
finest_cell_m: 0.04
