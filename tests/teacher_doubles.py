"""Teachers that misbehave on purpose: slow (to interrupt a run), held (to be caught mid-way) and
wrong (to be refused)."""

from __future__ import annotations

import time
from pathlib import Path

from pvlff.teachers.multiscale_segments import MultiScaleSegmenter
from pvlff.teachers.random_conv import RandomConvFeatures


class SlowSegmenter(MultiScaleSegmenter):
    def __init__(self, delay: float, **kwargs):
        super().__init__(**kwargs)
        self.delay = delay

    def __call__(self, frame):
        time.sleep(self.delay)
        return super().__call__(frame)


class HeldSegmenter(MultiScaleSegmenter):
    """Computes no frame until the file `release` exists."""

    def __init__(self, release: str, **kwargs):
        super().__init__(**kwargs)
        self.release = Path(release)

    def __call__(self, frame):
        while not self.release.exists():
            time.sleep(0.05)
        return super().__call__(frame)


class WrongWidthFeatures(RandomConvFeatures):
    """Says it is 64-d and returns 10 channels."""

    def __call__(self, frame):
        return super().__call__(frame)[..., :10]


class ShrinkingFeatures(RandomConvFeatures):
    """Features whose size changes from frame 2 on, as if the frames had differing sizes."""

    def __call__(self, frame):
        out = super().__call__(frame)
        return out[:-1] if frame.index >= 2 else out
