# @package _global_
# How the instance field learns, as published (the paper_* experiments and the Table III rows).
model:
  # true: the contrastive loss also moves the density through the rendering weights (the plain
  # composite); false: its gradient stops at the weights, so F_I learns on the geometry as it is
  instance_density_gradient: true
  losses:
    # true: positives and negatives are detached, so only 1 ray in group_size learns F_I;
    # false: the positive is pulled and the negatives pushed as well
    contrastive_anchors_only: true
data:
  rays:
    mask_choice: area  # a mask's chance follows its area, or uniform: every mask alike
    negatives: outside  # outside the chosen mask, or outside_containing: outside its containing masks too
