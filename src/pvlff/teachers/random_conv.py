"""A text-free dense feature stand-in: a fixed, seeded random-weight convolutional network.

Like DINO's features it describes appearance, not named classes, so it answers no prompt;
it stands in for the "DINO" row of the ablation on scenes where no DINO checkpoint is at hand.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from data_modules.scene import Frame
from pvlff.teachers.base import FeatureTeacher


class RandomConvFeatures(FeatureTeacher):
    def __init__(self, name: str, channels: list[int], seed: int):
        self.name = name
        generator = torch.Generator().manual_seed(seed)
        layers: list[nn.Module] = []
        widths = [3, *channels]
        for i, (cin, cout) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
            conv = nn.Conv2d(cin, cout, kernel_size=3, stride=1 if i == 0 else 2, padding=1)
            with torch.no_grad():
                conv.weight.copy_(torch.randn(conv.weight.shape, generator=generator) * (2.0 / (9 * cin)) ** 0.5)
                conv.bias.zero_()
            layers += [conv, nn.ReLU()] if i < len(channels) - 1 else [conv]
        self.net = nn.Sequential(*layers).eval()
        self._dim = channels[-1]

    @property
    def dim(self) -> int:
        return self._dim

    @property
    def has_text(self) -> bool:
        return False

    @torch.no_grad()
    def __call__(self, frame: Frame) -> np.ndarray:
        x = torch.from_numpy(frame.rgb).float().permute(2, 0, 1)[None] / 255.0 - 0.5
        return self.net(x)[0].permute(1, 2, 0).numpy().astype(np.float32)
