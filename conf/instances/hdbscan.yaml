# Instances from rendered F_I: HDBSCAN over a random sample of pixels, every pixel or point to the
# nearest leaf centre, coarser levels up the cluster tree (pvlff-eval and pvlff-query).
sample: 100000  # rendered F_I pixels clustered (the paper: 200,000 at 1/4 resolution); 20,000 leave small objects too few to form a cluster (benchmarks/RESULTS.md)
min_cluster_size: 100  # as published
min_samples: 10  # below min_cluster_size: faster, and more points kept out of noise
selection: leaf  # HDBSCAN's cluster selection: leaf (the finest clusters) or eom (the library's default, as published)
epsilon: tree  # HDBSCAN's cluster_selection_epsilon: clusters that split at a feature distance below it stay one (0: every split kept, as published); tree: read from the cluster tree's own split distances, their epsilon_quantile (with the realistic stand-ins on the dev rooms: PQ^scene 62.2 against 60.7 with the fixed 0.015 fitted to the clean stand-ins, mCov 64.6 against 63.9; benchmarks/RESULTS.md)
epsilon_quantile: 0.4  # epsilon=tree: this quantile of the tree's split distances (the closest 40% of the splits undone). Chosen again on the six dev rooms with the described teachers, whose image-cut masks split objects along superpixels and parts: PQ^scene 61.2, PQ things 44.1, mCov 66.7 against 58.5, 37.3, 65.0 at 0.2, 59.9, 40.5, 66.7 at 0.3 and 61.1, 44.5, 63.4 at 0.5 (benchmarks/RESULTS.md)
refit: false  # true: cluster again even if clusters of this checkpoint and settings are saved
