"""DINO ViT features (timm, local checkpoint): appearance features with no text side, for the
ablation row "DINO"."""

from __future__ import annotations

import numpy as np
import torch

from data_modules.scene import Frame
from pvlff.teachers.base import FeatureTeacher
from pvlff.teachers.checkpoints import load_weights, read_state_dict, require
from pvlff.teachers.openclip_features import resize_for_patches


class DinoFeatures(FeatureTeacher):
    def __init__(
        self,
        name: str,
        arch: str,
        checkpoint: str | None,
        input_short_side: int,
        mean: list[float],
        std: list[float],
        device: str,
    ):
        self.name = name
        timm = require("timm", "dino")
        self.model = timm.create_model(arch, pretrained=False, num_classes=0, dynamic_img_size=True)
        what = f"timm {arch}"
        state = read_state_dict(checkpoint, what, f"a DINO state dict for {arch}, e.g. dino_deitsmall8_pretrain.pth")
        state = {k: v for k, v in state.items() if not k.startswith("head.")}  # the DINO head is not used
        load_weights(self.model, state, checkpoint, what)
        self.model = self.model.to(device).eval()
        self.patch = self.model.patch_embed.patch_size[0]
        self.input_short_side, self.mean, self.std, self.device = input_short_side, mean, std, device

    @property
    def dim(self) -> int:
        return int(self.model.num_features)

    @property
    def has_text(self) -> bool:
        return False

    @torch.no_grad()
    def __call__(self, frame: Frame) -> np.ndarray:
        x = resize_for_patches(frame.rgb, self.input_short_side, self.patch, self.mean, self.std, self.device)
        grid = (x.shape[2] // self.patch, x.shape[3] // self.patch)
        tokens = self.model.forward_features(x)[:, self.model.num_prefix_tokens :]  # [1, gh * gw, C]
        return tokens.reshape(*grid, -1).float().cpu().numpy()
