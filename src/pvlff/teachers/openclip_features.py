"""OpenCLIP (open-clip-torch, local checkpoint) as a dense vision-language teacher, MaskCLIP-style:
the patch tokens of the last block are taken through its value and output projections only
(no query-key attention, which mixes every patch with the global token), then through the
final norm and projection into the joint image-text space. Its text tower encodes prompts."""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from data_modules.scene import Frame
from pvlff.teachers.base import TextAlignedTeacher
from pvlff.teachers.checkpoints import load_weights, read_state_dict, require

# keys of OpenAI's TorchScript checkpoints that are model settings, not weights
_OPENAI_SETTINGS = ("input_resolution", "context_length", "vocab_size")


def load_clip(arch: str, checkpoint: str | None, quick_gelu: bool, device: str):
    """An OpenCLIP model of architecture `arch` with weights from a local file, and its tokenizer."""
    open_clip = require("open_clip", "clip")
    model = open_clip.create_model(arch, pretrained=None, force_quick_gelu=quick_gelu)
    what = f"OpenCLIP {arch}"
    state = read_state_dict(checkpoint, what, f"an open_clip or OpenAI state dict of {arch}, e.g. ViT-B-32.pt")
    state = {k: v for k, v in state.items() if k not in _OPENAI_SETTINGS}
    load_weights(model, state, checkpoint, what)
    return model.to(device).eval(), open_clip.get_tokenizer(arch)


class ClipTextEncoder:
    """Prompts -> [P, C] L2-normalised embeddings from a CLIP text tower."""

    def __init__(self, model, tokenizer, template: str, device: str):
        self.model, self.tokenizer, self.template, self.device = model, tokenizer, template, device
        self.dim = int(model.text_projection.shape[1])

    @torch.no_grad()
    def encode(self, prompts: list[str]) -> np.ndarray:
        tokens = self.tokenizer([self.template.format(p) for p in prompts]).to(self.device)
        emb = self.model.encode_text(tokens).float()
        return F.normalize(emb, dim=-1).cpu().numpy()


def resize_for_patches(rgb: np.ndarray, short_side: int, patch: int, mean, std, device: str) -> torch.Tensor:
    """[1, 3, H', W'] normalised image, scaled so the short side is about `short_side` and both
    sides are multiples of the patch size."""
    h, w = rgb.shape[:2]
    scale = short_side / min(h, w)
    size = (max(1, round(h * scale / patch)) * patch, max(1, round(w * scale / patch)) * patch)
    x = torch.from_numpy(rgb).float().permute(2, 0, 1)[None] / 255.0
    x = F.interpolate(x, size=size, mode="bicubic", align_corners=False).clamp(0, 1)
    mean_t, std_t = torch.tensor(mean)[None, :, None, None], torch.tensor(std)[None, :, None, None]
    return ((x - mean_t) / std_t).to(device)


def _grid_positions(pos: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
    """Positional embeddings [1 + G, D] resampled to a patch grid (gh, gw): [1 + gh * gw, D]."""
    cls, patches = pos[:1], pos[1:]
    side = int(math.isqrt(len(patches)))
    patches = patches.reshape(1, side, side, -1).permute(0, 3, 1, 2)
    patches = F.interpolate(patches, size=grid, mode="bicubic", align_corners=False)
    return torch.cat([cls, patches.permute(0, 2, 3, 1).reshape(grid[0] * grid[1], -1)])


def _plain_attention(attn: torch.nn.Module) -> bool:
    """Whether an attention layer's value path is one fused in-projection's value rows and its
    output projection: torch's MultiheadAttention (open_clip 2.x-3.x) or open_clip 4's own
    Attention without scaled-cosine attention, head scaling or an inner norm."""
    weight, bias, out = (getattr(attn, k, None) for k in ("in_proj_weight", "in_proj_bias", "out_proj"))
    fused = weight is not None and bias is not None and weight.shape[0] == 3 * weight.shape[1]
    extras = getattr(attn, "scaled_cosine", False) or getattr(attn, "head_scale", None) is not None
    inner_norm = not isinstance(getattr(attn, "ln_inner", torch.nn.Identity()), torch.nn.Identity)
    return fused and isinstance(out, torch.nn.Linear) and not extras and not inner_norm


class OpenClipDense(TextAlignedTeacher):
    def __init__(
        self,
        name: str,
        arch: str,
        checkpoint: str | None,
        quick_gelu: bool,
        input_short_side: int,
        mean: list[float],
        std: list[float],
        prompt_template: str,
        device: str,
    ):
        self.name = name
        self.model, tokenizer = load_clip(arch, checkpoint, quick_gelu, device)
        visual = self.model.visual
        if getattr(visual, "attn_pool", None) is not None or not _plain_attention(
            visual.transformer.resblocks[-1].attn
        ):
            raise ValueError(f"OpenCLIP {arch}: MaskCLIP dense features need a plain ViT CLIP (e.g. ViT-B-16)")
        self.text = ClipTextEncoder(self.model, tokenizer, prompt_template, device)
        self.patch = visual.conv1.kernel_size[0]
        self.input_short_side, self.mean, self.std, self.device = input_short_side, mean, std, device

    @property
    def dim(self) -> int:
        return self.text.dim

    @torch.no_grad()
    def __call__(self, frame: Frame) -> np.ndarray:
        visual = self.model.visual
        x = resize_for_patches(frame.rgb, self.input_short_side, self.patch, self.mean, self.std, self.device)
        tokens = visual.conv1(x)  # [1, D, gh, gw]
        grid = tuple(tokens.shape[2:])
        tokens = tokens.flatten(2).transpose(1, 2)  # [1, gh * gw, D]
        cls = visual.class_embedding.reshape(1, 1, -1).to(tokens.dtype)
        x = torch.cat([cls, tokens], dim=1) + _grid_positions(visual.positional_embedding, grid)
        x = visual.ln_pre(x)
        blocks = visual.transformer.resblocks
        for block in blocks[:-1]:
            x = block(x)
        attn = blocks[-1].attn
        d = attn.in_proj_weight.shape[1]
        values = F.linear(blocks[-1].ln_1(x), attn.in_proj_weight[2 * d :], attn.in_proj_bias[2 * d :])
        patches = visual.ln_post(attn.out_proj(values)[:, 1:]) @ visual.proj  # [1, gh * gw, C]
        return patches.reshape(*grid, -1).float().cpu().numpy()
