# pvlff-query: ask a trained field where phrases apply: relevancy pictures of chosen views, the 3D
# points that match (PLY) and the instances that match (JSON), e.g.
#   pvlff-query 'phrases=[sofa,"a place to sleep"]'
defaults:
  - paths: default
  - hydra: default
  - instances: hdbscan  # the clusters pvlff-eval saved beside the checkpoint are reused when they match
  - _self_

task_name: query
run_dir: latest  # a pvlff-train run folder, one of its checkpoints (.ckpt), or latest: the newest run
train_dir: ${paths.output_root}/train  # where run_dir=latest looks (runs/* and multiruns/*/*: the run whose training started last)
checkpoint: last.ckpt  # in <run_dir>/checkpoints, or an absolute path (unused when run_dir is a .ckpt)
output_dir: ${hydra:runtime.output_dir}
phrases: ???  # what to look for, e.g. phrases='[sofa,"the rug"]'
max_phrases: 32  # more are refused: each costs a relevancy picture per view
views: test  # the views whose rendered F_I is clustered (as pvlff-eval), and the first pictured
pictures:
  frames: []  # frame ids to picture (as the scene names them); empty: per phrase, the `count` of `views` that see most of its matching points
  count: 3
  depth_tolerance_m: 0.05  # a point is seen by a view where it lies this close to the view's depth
seed: 0
chunk: 2048  # rays (or points) per forward pass
relevancy:
  # vocabulary: a phrase is read through the vocabulary's prompts and matches where the field's
  # most similar prompt is one it names, lerf where it names none (a synonym or a paraphrase finds
  # what its name finds); lerf: LERF's relevancy against the canonical negatives alone
  # (src/pvlff/inference/relevancy.py). Chosen on the dev rooms (benchmarks/phrase_queries.py,
  # benchmarks/RESULTS.md)
  rule: vocabulary
  vocabulary:
    source: classes  # classes (the scene's class names), file or list, as pvlff-eval's prompts
    file: null
    words: []
    max: 1024
    # in units of the vocabulary's own spread of text similarities (std of its pairwise cosines),
    # so no cosine of a particular text encoder: a phrase names the prompts within own_margin of
    # its most similar prompt, if it is as close to that prompt as the prompt's nearest prompt of
    # another class is (less gate_margin) and closer than every negative
    own_margin: 0.25
    gate_margin: 0.0
  negatives: [object, things, stuff, texture]  # LERF's canonical phrases
  scale: 1.0  # what a cosine lead is measured in: 1 (raw cosines, as LERF) or scene (the spread of the scene's own similarities to the negatives, read from its points without labels)
  temperature: 10.0  # on cosine similarities (LERF: 1, which keeps relevancy within 0.35-0.65 for the margins seen here)
  # lerf: a point or pixel matches where its relevancy reaches this: 0.7 at temperature 10 is a cosine
  # lead of 0.085 over every negative. Chosen on the dev rooms with the default (realistic) teacher,
  # whose cosines sit within a few hundredths (benchmarks/phrase_queries.py, benchmarks/RESULTS.md):
  # class names match their class at IoU 0.60 on room-s0, where 0.95 (fitted to the clean
  # stand-in's exact embeddings) matched nothing
  threshold: 0.7
match:
  level: auto  # auto: per phrase, the hierarchy level whose segments best cover the matching points; or a level (0: the leaves)
  min_share: 0.5  # an instance matches where at least this share of its points match
points_voxel_m: 0.02  # scenes without a labelled point cloud: their depth fused at this voxel size
