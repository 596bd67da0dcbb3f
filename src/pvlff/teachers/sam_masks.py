"""Segment Anything (segment-anything, local checkpoint) as the class-agnostic mask teacher,
with the published filtering: masks of <= min_area pixels dropped, a mask with IoU > max_iou to
an already kept one dropped, nested masks kept, and no cap on their number."""

from __future__ import annotations

from functools import partial

import numpy as np
import torch

from data_modules.scene import Frame
from pvlff.teachers.base import InstanceTeacher, filter_masks
from pvlff.teachers.checkpoints import load_weights, read_state_dict, require


def build_sam(encoder: dict, image_size: int):
    """SAM with the given ViT image encoder ({embed_dim, depth, num_heads, global_attn_indexes})."""
    modeling = require("segment_anything.modeling", "sam")
    patch, prompt_dim = 16, 256
    grid = image_size // patch
    return modeling.Sam(
        image_encoder=modeling.ImageEncoderViT(
            depth=encoder["depth"],
            embed_dim=encoder["embed_dim"],
            img_size=image_size,
            mlp_ratio=4,
            norm_layer=partial(torch.nn.LayerNorm, eps=1e-6),
            num_heads=encoder["num_heads"],
            patch_size=patch,
            qkv_bias=True,
            use_rel_pos=True,
            global_attn_indexes=list(encoder["global_attn_indexes"]),
            window_size=14,
            out_chans=prompt_dim,
        ),
        prompt_encoder=modeling.PromptEncoder(
            embed_dim=prompt_dim,
            image_embedding_size=(grid, grid),
            input_image_size=(image_size, image_size),
            mask_in_chans=16,
        ),
        mask_decoder=modeling.MaskDecoder(
            num_multimask_outputs=3,
            transformer=modeling.TwoWayTransformer(depth=2, embedding_dim=prompt_dim, mlp_dim=2048, num_heads=8),
            transformer_dim=prompt_dim,
            iou_head_depth=3,
            iou_head_hidden_dim=256,
        ),
        pixel_mean=[123.675, 116.28, 103.53],
        pixel_std=[58.395, 57.12, 57.375],
    ).eval()


class SamMasks(InstanceTeacher):
    def __init__(
        self,
        name: str,
        checkpoint: str | None,
        encoder: dict,
        image_size: int,
        device: str,
        generator: dict,
        min_area: int,
        max_iou: float,
    ):
        self.name = name
        what = f"SAM (image encoder {dict(encoder)}, {image_size} px)"
        state = read_state_dict(checkpoint, what, "e.g. sam_vit_h_4b8939.pth from the segment-anything release")
        sam = build_sam(encoder, image_size)
        load_weights(sam, state, checkpoint, what)
        amg = require("segment_anything.automatic_mask_generator", "sam")
        self.generator = amg.SamAutomaticMaskGenerator(sam.to(device), **generator)
        self.min_area = min_area
        self.max_iou = max_iou

    @torch.no_grad()
    def __call__(self, frame: Frame) -> np.ndarray:
        records = sorted(self.generator.generate(frame.rgb), key=lambda r: -r["predicted_iou"])
        if not records:
            return np.zeros((0, *frame.rgb.shape[:2]), bool)
        return filter_masks(np.stack([r["segmentation"] for r in records]), self.min_area, self.max_iou)
