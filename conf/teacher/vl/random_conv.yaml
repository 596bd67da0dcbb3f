# Text-free appearance features (a stand-in for DINO in the ablation); no prompts.
_target_: pvlff.teachers.random_conv.RandomConvFeatures
name: random_conv
channels: [32, 64, 64]  # stride 1, 2, 2: features at 1/4 resolution
seed: 0
