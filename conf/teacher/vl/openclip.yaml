# OpenCLIP dense features, MaskCLIP-style (needs the `clip` extra and a local checkpoint).
_target_: pvlff.teachers.openclip_features.OpenClipDense
name: openclip
arch: ViT-B-16
checkpoint: null  # path to a local state dict, e.g. an OpenAI ViT-B-16.pt; nothing is downloaded
quick_gelu: true  # true for OpenAI weights
input_short_side: 448
mean: [0.48145466, 0.4578275, 0.40821073]
std: [0.26862954, 0.26130258, 0.27577711]
prompt_template: "{}"
device: cpu
