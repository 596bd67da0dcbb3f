# Instances from rendered F_I: HDBSCAN over a random sample of pixels, every pixel or point to the
# nearest leaf centre, coarser levels up the cluster tree (pvlff-eval and pvlff-query).
sample: 100000  # rendered F_I pixels clustered (the paper: 200,000 at 1/4 resolution); 20,000 leave small objects too few to form a cluster (benchmarks/RESULTS.md)
min_cluster_size: 100  # as published
min_samples: 10  # below min_cluster_size: faster, and more points kept out of noise
selection: leaf  # HDBSCAN's cluster selection: leaf (the finest clusters) or eom (the library's default, as published)
epsilon: 0.015  # HDBSCAN's cluster_selection_epsilon: clusters that split at a feature distance below it stay one (the pieces of one object part at 0.003-0.015, objects at 0.05 and more on the built-in scenes; 0: every split kept, as published; benchmarks/RESULTS.md); tree: read from the cluster tree's own split distances (epsilon_quantile)
epsilon_quantile: 0.13  # epsilon=tree: this quantile of the tree's split distances (the closest 13% of the splits undone)
level: 0  # 0: the finest instances (the leaves, as evaluated); higher: coarser, up the cluster tree
refit: false  # true: cluster again even if clusters of this checkpoint and settings are saved
