# Instances from rendered F_I: HDBSCAN over a random sample of pixels, every pixel or point to the
# nearest leaf centre, coarser levels up the cluster tree (pvlff-eval and pvlff-query).
sample: 100000  # rendered F_I pixels clustered (the paper: 200,000 at 1/4 resolution); 20,000 leave small objects too few to form a cluster (benchmarks/RESULTS.md)
min_cluster_size: 100  # as published
min_samples: 10  # below min_cluster_size: faster, and more points kept out of noise
selection: leaf  # HDBSCAN's cluster selection: leaf (the finest clusters) or eom (the library's default, as published)
epsilon: tree  # HDBSCAN's cluster_selection_epsilon: clusters that split at a feature distance below it stay one (0: every split kept, as published); tree: read from the cluster tree's own split distances, their epsilon_quantile (on the dev rooms 0.018-0.027: PQ^scene 62.2 against 60.7 with the fixed 0.015 fitted to the clean stand-ins, mCov 64.6 against 63.9; benchmarks/RESULTS.md)
epsilon_quantile: 0.2  # epsilon=tree: this quantile of the tree's split distances (the closest fifth of the splits undone; chosen on the dev rooms from 0.1, 0.13, 0.2, 0.3)
refit: false  # true: cluster again even if clusters of this checkpoint and settings are saved
