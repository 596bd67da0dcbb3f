"""Per-frame corrections of what a capture hands over: the camera pose (model.camera_opt, as
nerfstudio's camera optimizer: c2w @ exp(delta) in the camera's own frame, SO3xR3 or SE3) and the
colour (model.appearance: a gain and an offset per channel, what auto exposure and white balance
change). Held-out frames keep identity corrections until evaluation aligns them
(pvlff.inference.camera_alignment)."""

from __future__ import annotations

import torch
from torch import nn

CAMERA_MODES = ("off", "so3xr3", "se3")
APPEARANCE_MODES = ("off", "affine")


def mode_name(value, modes: tuple[str, ...], where: str) -> str:
    """A mode from its config value (YAML reads `off` as false)."""
    name = "off" if value is False or value is None else str(value)
    if name not in modes:
        raise ValueError(f"{where} must be one of {modes}, got {value!r}")
    return name


def _skew(w: torch.Tensor) -> torch.Tensor:
    """[N, 3, 3] cross-product matrices of w [N, 3]."""
    zero = torch.zeros_like(w[:, 0])
    x, y, z = w.unbind(-1)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).view(-1, 3, 3)


def _series(theta2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """sin t / t, (1 - cos t) / t^2 and (t - sin t) / t^3 of t^2 [N, 1, 1], with their Taylor
    series near 0 (where the quotients lose their digits and their gradients)."""
    small = theta2 < 1e-6
    t2 = torch.where(small, torch.ones_like(theta2), theta2)
    t = t2.sqrt()
    a = torch.where(small, 1 - theta2 / 6, t.sin() / t)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - t.cos()) / t2)
    c = torch.where(small, 1 / 6 - theta2 / 120, (t - t.sin()) / (t2 * t))
    return a, b, c


def correction_matrices(delta: torch.Tensor, mode: str) -> torch.Tensor:
    """[N, 4, 4] rigid transforms of delta [N, 6] (translation in metres, rotation vector in
    radians): SO3xR3 takes the two apart (exp of the rotation, the translation as is), SE3 is the
    exponential of the twist (the translation bent along the rotation)."""
    tau, omega = delta[:, :3], delta[:, 3:]
    k = _skew(omega)
    a, b, c = _series((omega * omega).sum(-1).view(-1, 1, 1))
    eye = torch.eye(3, dtype=delta.dtype, device=delta.device)
    rot = eye + a * k + b * (k @ k)
    t = tau if mode != "se3" else ((eye + b * k + c * (k @ k)) @ tau[..., None])[..., 0]
    top = torch.cat([rot, t[..., None]], -1)
    bottom = torch.zeros_like(top[:, :1]).index_fill(-1, torch.tensor([3], device=delta.device), 1.0)
    return torch.cat([top, bottom], 1)


class CameraCorrections(nn.Module):
    """delta [num_frames, 6]: each frame's correction, zero (identity) until trained or aligned."""

    def __init__(self, num_frames: int, mode: str):
        super().__init__()
        self.mode = mode_name(mode, CAMERA_MODES, "model.camera_opt.mode")
        self.delta = nn.Parameter(torch.zeros(num_frames, 6), requires_grad=self.mode != "off")

    def apply(self, poses: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
        """The corrected camera-to-world poses [R, 4, 4] of poses [R, 4, 4] of frames [R]."""
        return self.corrected(poses, self.delta[frames])

    def corrected(self, poses: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
        """Poses [R, 4, 4] with corrections delta [R, 6] applied as this module applies its own
        (SE3 where its mode is se3, else SO3xR3: an aligned held-out frame of a run without
        refinement too)."""
        return poses @ correction_matrices(delta, "se3" if self.mode == "se3" else "so3xr3")

    def prior(self, frames: torch.Tensor, metres: float, radians: float) -> torch.Tensor:
        """The corrections' Gaussian prior over the distinct frames [R] of a batch: mean of
        (|t| / metres)^2 + (|w| / radians)^2."""
        d = self.delta[frames.unique()]
        return ((d[:, :3] / metres) ** 2).sum(-1).mean() + ((d[:, 3:] / radians) ** 2).sum(-1).mean()


class FrameColour(nn.Module):
    """log_gain and offset [num_frames, 3]: a frame's rendered colour c becomes c * exp(log_gain) +
    offset, channel by channel (identity at zero)."""

    def __init__(self, num_frames: int, mode: str):
        super().__init__()
        self.mode = mode_name(mode, APPEARANCE_MODES, "model.appearance.mode")
        trained = self.mode != "off"
        self.log_gain = nn.Parameter(torch.zeros(num_frames, 3), requires_grad=trained)
        self.offset = nn.Parameter(torch.zeros(num_frames, 3), requires_grad=trained)

    def apply(self, rgb: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
        """rgb [R, 3] of rays of frames [R] as those frames' camera took them."""
        return self.coloured(rgb, self.log_gain[frames], self.offset[frames])

    @staticmethod
    def coloured(rgb: torch.Tensor, log_gain: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
        """rgb [R, 3] with a gain and offset ([R, 3] or [3]) applied."""
        return rgb * log_gain.exp() + offset
