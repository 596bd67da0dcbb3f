# LSeg features computed by LSeg's own code (features.hdf, [N, h, w, 512] fp16), with
# CLIP ViT-B/32's text tower (LSeg's text side) for prompts. Needs the `clip` extra.
_target_: pvlff.teachers.lseg_features.LSegFeatureFile
name: lseg
path: ???  # <scene>/features.hdf
dataset: features/lseg
text_arch: ViT-B-32
text_checkpoint: null  # path to OpenAI's ViT-B-32.pt (local)
quick_gelu: true
prompt_template: "{}"
device: cpu
