# @package _global_
# The trained run that pvlff-eval, pvlff-query and pvlff-view read, and how they render it.
run_dir: latest  # a pvlff-train run folder, one of its checkpoints (.ckpt), or latest: the run (single run or sweep job) whose training started last
train_dir: ${paths.output_root}/train  # where run_dir=latest looks (runs/* and multiruns/*/*)
checkpoint: last.ckpt  # in <run_dir>/checkpoints, or an absolute path (unused when run_dir is a .ckpt)
views: test  # the views rendered and clustered: test (held out, the default) or train (the views the published code evaluated)
chunk: 2048  # rays (or points) per forward pass; 2048 rays render a view faster than 4096 on 2 cores, with the same output (benchmarks/RESULTS.md)
seed: 0  # of the pixels the instance clusters are fitted on
