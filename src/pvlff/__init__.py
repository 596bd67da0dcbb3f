"""pvlff: open-vocabulary 3D panoptic maps with panoptic vision-language feature fields."""

__version__ = "0.1.0"
