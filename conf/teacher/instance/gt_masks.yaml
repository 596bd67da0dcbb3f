# DIAGNOSIS ONLY: one mask per ground-truth (class, instance) segment of each frame, the ceiling
# of field + clustering with perfect masks (benchmarks/RESULTS.md, the oracle ladder). Scenes
# without GT instances are refused.
_target_: pvlff.teachers.gt_masks.GroundTruthMasks
name: gt_masks
min_area: 0  # pixels; masks of at most this many are dropped
