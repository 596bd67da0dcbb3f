"""Teachers that misbehave on purpose: slow (to interrupt a run) and wrong (to be refused)."""

from __future__ import annotations

import time

from pvlff.teachers.multiscale_segments import MultiScaleSegmenter
from pvlff.teachers.random_conv import RandomConvFeatures


class SlowSegmenter(MultiScaleSegmenter):
    def __init__(self, delay: float, **kwargs):
        super().__init__(**kwargs)
        self.delay = delay

    def __call__(self, frame):
        time.sleep(self.delay)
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
