# DINO ViT features, no text side (needs the `dino` extra and a local checkpoint).
_target_: pvlff.teachers.dino_features.DinoFeatures
name: dino
arch: vit_small_patch8_224
checkpoint: null  # e.g. dino_deitsmall8_pretrain.pth
input_short_side: 448
mean: [0.485, 0.456, 0.406]
std: [0.229, 0.224, 0.225]
device: cpu
