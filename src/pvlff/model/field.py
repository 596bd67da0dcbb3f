"""The panoptic feature field: a reconstruction branch (HHE_1 -> density, geometric feature F_G,
colour) and feature heads for semantics F_S and instances F_I.

The ablation switches are the columns of the paper's Table III:
- feature_hhe: a second HHE (HHE_2) for the feature heads exists;
- feature_decoupling: F_S is decoded from F_G of HHE_1 and F_I from HHE_2, instead of both
  heads sharing one trunk (HHE_2 with feature_hhe, else HHE_1's F_G);
- instance_feature: the instance head exists;
- semantic_dim = 0: no semantic teacher, no semantic head.
(Slow-center is a loss switch, in pvlff.model.losses.)
"""

from __future__ import annotations

import math

import torch
from hydra.utils import instantiate
from torch import nn

from pvlff.model.encoding import HybridHashEncoding


class _TruncExp(torch.autograd.Function):
    """exp(x) whose gradient is clamped, so early huge densities do not blow up training."""

    @staticmethod
    @torch.amp.custom_fwd(device_type="cuda", cast_inputs=torch.float32)  # densities in fp32 under autocast
    def forward(ctx, x):
        ctx.save_for_backward(x)
        return torch.exp(x.clamp(max=15.0))

    @staticmethod
    @torch.amp.custom_bwd(device_type="cuda")
    def backward(ctx, grad):
        (x,) = ctx.saved_tensors
        return grad * torch.exp(x.clamp(-15.0, 15.0))


def trunc_exp(x: torch.Tensor) -> torch.Tensor:
    return _TruncExp.apply(x)


def mlp(in_dim: int, width: int, hidden_layers: int, out_dim: int) -> nn.Sequential:
    """`hidden_layers` ReLU layers of `width`, then a linear output layer."""
    layers: list[nn.Module] = []
    dim = in_dim
    for _ in range(hidden_layers):
        layers += [nn.Linear(dim, width), nn.ReLU(inplace=True)]
        dim = width
    layers.append(nn.Linear(dim, out_dim))
    return nn.Sequential(*layers)


def spherical_harmonics(d: torch.Tensor) -> torch.Tensor:
    """Real spherical harmonics of degrees 0-3 (16 coefficients) of unit directions d [N, 3]."""
    x, y, z = d.unbind(-1)
    xx, yy, zz = x * x, y * y, z * z
    return torch.stack(
        [
            torch.full_like(x, 0.28209479177387814),
            -0.48860251190291987 * y,
            0.48860251190291987 * z,
            -0.48860251190291987 * x,
            1.0925484305920792 * x * y,
            -1.0925484305920792 * y * z,
            0.94617469575755997 * zz - 0.31539156525251999,
            -1.0925484305920792 * x * z,
            0.54627421529603959 * (xx - yy),
            0.59004358992664352 * y * (-3.0 * xx + yy),
            2.8906114426405538 * x * y * z,
            0.45704579946446572 * y * (1.0 - 5.0 * zz),
            0.3731763325901154 * z * (5.0 * zz - 3.0),
            0.45704579946446572 * x * (1.0 - 5.0 * zz),
            1.4453057213202769 * z * (xx - yy),
            0.59004358992664352 * x * (-xx + 3.0 * yy),
        ],
        dim=-1,
    )


class PanopticField(nn.Module):
    FEATURE_PARTS = ("hhe_2", "semantic", "instance")  # submodules of the feature heads, not of reconstruction

    def __init__(
        self,
        hhe_1: HybridHashEncoding,
        hhe_2: HybridHashEncoding | None,
        geo_feat_dim: int,
        density_mlp: dict,
        color_mlp: dict,
        semantic_dim: int,
        semantic_code_dim: int | None,
        semantic_mlp: dict,
        semantic_code_mlp: dict,
        instance_dim: int,
        instance_mlp: dict,
        feature_decoupling: bool,
    ):
        super().__init__()
        self.feature_hhe = hhe_2 is not None
        if feature_decoupling and not self.feature_hhe:
            raise ValueError("feature_decoupling needs feature_hhe: F_I is decoded from the second HHE")
        self.feature_decoupling = feature_decoupling
        self.hhe_1, self.hhe_2 = hhe_1, hhe_2
        self.density = mlp(hhe_1.out_dim, density_mlp["width"], density_mlp["hidden_layers"], 1 + geo_feat_dim)
        self.color = mlp(16 + geo_feat_dim, color_mlp["width"], color_mlp["hidden_layers"], 3)
        # the trunk the feature heads share: HHE_2's encoding, or F_G without a feature HHE
        feature_trunk = hhe_2.out_dim if self.feature_hhe else geo_feat_dim
        self.semantic_on_trunk = self.feature_hhe and not feature_decoupling
        self.semantic_in_dim = feature_trunk if self.semantic_on_trunk else geo_feat_dim
        # the head outputs the teacher's features, or their first semantic_code_dim principal
        # coordinates (the module decodes them: data_modules.semantic_code)
        if semantic_dim and semantic_code_dim is not None and not 0 < semantic_code_dim <= semantic_dim:
            raise ValueError(
                f"model.semantic_code_dim={semantic_code_dim}: must lie in 1..{semantic_dim}, the teacher's "
                "width, or be null (the teacher's features themselves)"
            )
        self.semantic_out_dim = semantic_code_dim or semantic_dim
        head = semantic_mlp if semantic_code_dim is None else semantic_code_mlp
        self.semantic = (
            mlp(self.semantic_in_dim, head["width"], head["hidden_layers"], self.semantic_out_dim)
            if semantic_dim > 0
            else None
        )
        self.instance = (
            mlp(feature_trunk, instance_mlp["width"], instance_mlp["hidden_layers"], instance_dim)
            if instance_dim > 0
            else None
        )
        self.semantic_dim, self.instance_dim, self.geo_feat_dim = semantic_dim, instance_dim, geo_feat_dim

    def geometry(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Density [N] and geometric feature F_G [N, G] at normalised points x [N, 3]."""
        h = self.density(self.hhe_1(x))
        return trunc_exp(h[:, 0] - 1.0), h[:, 1:]

    @property
    def instance_branch(self) -> tuple[str, ...]:
        """The submodules that `instance_trunk` and the instance head read."""
        return ("hhe_2", "instance") if self.feature_hhe else ("hhe_1", "density", "instance")

    def instance_trunk(self, x: torch.Tensor) -> torch.Tensor:
        """What the instance head decodes [N, T] at normalised points x [N, 3]: HHE_2's encoding,
        or F_G without a feature HHE."""
        return self.hhe_2(x) if self.feature_hhe else self.geometry(x)[1]

    def colour(self, dirs: torch.Tensor, geo: torch.Tensor) -> torch.Tensor:
        """Colour [N, 3] seen along unit directions dirs [N, 3] at points of F_G geo [N, G]."""
        return torch.sigmoid(self.color(torch.cat([spherical_harmonics(dirs), geo], -1)))

    def features(self, x: torch.Tensor, geo: torch.Tensor) -> dict[str, torch.Tensor]:
        """What the feature heads decode at normalised points x [N, 3] with their F_G [N, G]:
        semantic_in [N, semantic_in_dim] and instance_in [N, T], each where its head exists (the
        heads decode them per sample or after compositing: PanopticFieldModule)."""
        trunk = self.hhe_2(x) if self.feature_hhe else geo
        out = {}
        if self.semantic is not None:
            out["semantic_in"] = trunk if self.semantic_on_trunk else geo
        if self.instance is not None:
            out["instance_in"] = trunk
        return out

    def forward(self, x: torch.Tensor, dirs: torch.Tensor) -> dict[str, torch.Tensor]:
        """Every output at every point: sigma, rgb, and the feature heads' inputs (see `features`)."""
        sigma, geo = self.geometry(x)
        return {"sigma": sigma, "rgb": self.colour(dirs, geo), **self.features(x, geo)}


def hybrid_hash_encoding(settings: dict, cube_side: float) -> HybridHashEncoding:
    """An HHE from its config (conf/model/hhe/): the grid's finest resolution follows the scene
    cube's side (metres) / finest_cell_m unless the config fixes it."""
    grid = settings["grid"]
    finest = grid["finest_resolution"] or math.ceil(cube_side / settings["finest_cell_m"])
    return HybridHashEncoding(instantiate(grid, finest_resolution=finest), instantiate(settings["frequency"]))


def build_field(model: dict, cube_side: float, semantic_dim: int) -> PanopticField:
    """The field of the model settings (conf/model/pvlff.yaml, resolved) for a scene cube of side
    `cube_side` metres and a semantic teacher of `semantic_dim` channels (0: none)."""
    return PanopticField(
        hhe_1=hybrid_hash_encoding(model["hhe_1"], cube_side),
        hhe_2=hybrid_hash_encoding(model["hhe_2"], cube_side) if model["feature_hhe"] else None,
        geo_feat_dim=model["geo_feat_dim"],
        density_mlp=model["density_mlp"],
        color_mlp=model["color_mlp"],
        semantic_dim=semantic_dim,
        semantic_code_dim=model.get("semantic_code_dim") if semantic_dim > 0 else None,  # none in older checkpoints
        semantic_mlp=model["semantic_mlp"],
        semantic_code_mlp=model.get("semantic_code_mlp", model["semantic_mlp"]),  # older checkpoints: one head
        instance_dim=model["instance_dim"] if model["instance_feature"] else 0,
        instance_mlp=model["instance_mlp"],
        feature_decoupling=model["feature_decoupling"],
    )
