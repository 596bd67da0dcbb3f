"""The LightningModule: renders ray batches through the panoptic field and applies the losses."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from hydra.utils import instantiate
from lightning import LightningModule

from pvlff.model.bounds import SceneCube
from pvlff.model.camera_refinement import CameraCorrections, FrameColour
from pvlff.model.field import build_field
from pvlff.model.losses import (
    contrastive_loss,
    depth_loss,
    depth_weights,
    psnr,
    rgb_loss,
    semantic_loss,
    slow_center_loss,
)
from pvlff.model.rendering import camera_rays, composite, midpoints, render_weights, stratified_bins
from pvlff.model.settings import (
    AppearanceSettings,
    CameraOptSettings,
    LossSettings,
    SamplingSettings,
    SlowCenterSettings,
    from_mapping,
)
from pvlff.model.slow_center import EmaCopy, MaskCentres

RENDERINGS = ("per_sample", "deferred")  # how a feature head meets the compositing
# what checkpoints written before per-frame corrections trained: none
UNCORRECTED = {
    "camera_opt": {"mode": False, "lr": 0.0, "prior_weight": 0.0, "prior_cm": 1.0, "prior_deg": 1.0},
    "appearance": {"mode": False, "lr": 0.0},
}


class PanopticFieldModule(LightningModule):
    """Every constructor argument but the cameras is a plain value saved as a hyperparameter, so
    that `load_from_checkpoint(path)` alone rebuilds the field (the cameras come back from the
    state dict)."""

    def __init__(
        self,
        model: dict,  # the resolved `model` config group (conf/model/pvlff.yaml)
        cube_centre: list[float],  # [3] metres
        cube_half: float,  # metres
        semantic_dim: int,  # the semantic teacher's channels, 0 without one
        num_masks: int,  # instance masks of the scene's teacher, over all frames
        num_frames: int,
        scene_fingerprint: str,  # written into checkpoints, checked by evaluation
        intrinsics: torch.Tensor | None = None,  # [3, 3]
        ray_transform: torch.Tensor | None = None,  # [3, 3], see data_modules.camera
        poses: torch.Tensor | None = None,  # [num_frames, 4, 4] camera-to-world
        semantic_code: tuple[torch.Tensor, torch.Tensor] | None = None,  # mean [C], axes [k, C] (semantic_code_dim k)
    ):
        super().__init__()
        self.save_hyperparameters(ignore=["intrinsics", "ray_transform", "poses", "semantic_code"])
        # checkpoints older than the deferred instance head decoded F_I at every sample
        self.instance_rendering = model.get("instance_rendering", "per_sample")
        for key, value in (
            ("semantic_rendering", model["semantic_rendering"]),
            ("instance_rendering", self.instance_rendering),
        ):
            if value not in RENDERINGS:
                raise ValueError(f"{key} must be per_sample or deferred, got {value!r}")
        self.cube = SceneCube(np.asarray(cube_centre, dtype=np.float64), float(cube_half))
        self.field = build_field(model, 2 * self.cube.half, semantic_dim)
        self.occupancy = instantiate(model["occupancy"])
        self.scene_fingerprint = scene_fingerprint  # a hyperparameter: evaluation checks it against the scene
        # steps taken, kept in the state dict: a loaded field renders as its training left it
        self.register_buffer("steps_trained", torch.zeros((), dtype=torch.long))
        self.register_buffer("intrinsics", torch.zeros(3, 3) if intrinsics is None else intrinsics.float())
        self.register_buffer("ray_transform", torch.eye(3) if ray_transform is None else ray_transform.float())
        self.register_buffer("poses", torch.zeros(num_frames, 4, 4) if poses is None else poses.float())
        # the semantic head renders codes: F_S = code_mean + z @ code_axes (data_modules.semantic_code)
        code_dim = model.get("semantic_code_dim")  # checkpoints written before codes have none
        self.coded = self.field.semantic is not None and code_dim is not None
        if self.coded:
            k = code_dim
            mean, axes = semantic_code or (torch.zeros(semantic_dim), torch.zeros(k, semantic_dim))
            if tuple(axes.shape) != (k, semantic_dim) or tuple(mean.shape) != (semantic_dim,):
                raise ValueError(
                    f"semantic code mean {tuple(mean.shape)}, axes {tuple(axes.shape)}: expected "
                    f"[{semantic_dim}] and [{k}, {semantic_dim}]"
                )
            self.register_buffer("code_mean", mean.float())
            self.register_buffer("code_axes", axes.float())
        # checkpoints older than the colour floor rendered the colour at every sample
        sampling = {"render_colour_min_weight": None, **model["sampling"]}
        self.sampling = from_mapping(SamplingSettings, sampling, "model.sampling")
        # checkpoints older than the depth weighting weighed every ray's semantic term alike
        losses = {"semantic_depth_power": 0.0, **model["losses"]}
        self.loss_cfg = from_mapping(LossSettings, losses, "model.losses")
        self.slow_cfg = from_mapping(SlowCenterSettings, model["slow_center"], "model.slow_center")
        self.camera_cfg = from_mapping(
            CameraOptSettings, model.get("camera_opt", UNCORRECTED["camera_opt"]), "model.camera_opt"
        )
        self.appearance_cfg = from_mapping(
            AppearanceSettings, model.get("appearance", UNCORRECTED["appearance"]), "model.appearance"
        )
        self.camera = CameraCorrections(num_frames, self.camera_cfg.mode)
        self.appearance = FrameColour(num_frames, self.appearance_cfg.mode)
        self.semantic_rendering, self.background = model["semantic_rendering"], model["background"]
        self.feature_lr = model["feature_lr"]
        self.instance_density_gradient = model["instance_density_gradient"]
        self.use_slow_center = self.slow_cfg.enabled and self.field.instance is not None and num_masks > 0
        if self.use_slow_center:
            self.ema = EmaCopy(self.field, self.slow_cfg.ema_decay, self.field.instance_branch)
            self.centres = MaskCentres(num_masks, self.field.instance_dim, self.slow_cfg.centre_momentum)

    # rendering -------------------------------------------------------------------------------
    def _edges(self, origins, dirs, near, far) -> torch.Tensor:
        s = self.sampling
        warm = self.occupancy.updates > 0 and self.steps_trained >= s.warmup_steps
        if not warm:
            return stratified_bins(near, far, s.dense_samples, jitter=self.training)
        # rendering whole views affords more samples than a training step (same grid, same field)
        importance, uniform = s.importance(self.training)
        return self.occupancy.sample(
            origins,
            dirs,
            near,
            far,
            self.cube.to_unit,
            s.probes,
            importance,
            uniform,
            self.training,
            self.occupancy.resolution / (s.importance_depth_cells * 2 * self.cube.half),
        )

    def render_rays(self, origins: torch.Tensor, dirs: torch.Tensor, features: bool = True) -> dict[str, torch.Tensor]:
        """Render rays [R, 3]: rgb [R, 3], depth [R] (planar), opacity [R], and with `features`
        semantic [R, C], instance [R, D] (normalised), the feature samples' weights [R, K] and
        points [R, K, 3]."""
        near, far = self.cube.ray_range(origins, dirs, self.sampling.min_near)
        edges = self._edges(origins, dirs, near, far)
        t = midpoints(edges)  # [R, S]
        r, s = t.shape
        points = self.cube.to_unit(origins[:, None] + t[..., None] * dirs[:, None])  # [R, S, 3]
        unit_dirs = F.normalize(dirs, dim=-1)[:, None].expand(r, s, 3).reshape(-1, 3)
        sigma, geo = self.field.geometry(points.reshape(-1, 3))
        weights = render_weights(sigma.view(r, s), edges, dirs.norm(dim=-1))
        rgb = self._colour(unit_dirs, geo, weights.reshape(-1))
        opacity = weights.sum(-1)
        result = {
            "rgb": composite(weights, rgb.view(r, s, 3)) + (1 - opacity[:, None]) * self.background,
            "depth": composite(weights, t[..., None])[:, 0],
            "opacity": opacity,
            "samples_per_ray": torch.tensor(float(s)),
        }
        if not features:
            return result
        # the feature heads see only the K samples of highest weight per ray: the rest add almost
        # nothing to a composite that is normalised (F_I) or dominated by the surface (F_S)
        k = min(s, self.sampling.feature_samples or s)
        keep = weights.detach().topk(k, dim=-1).indices if k < s else torch.arange(s, device=t.device).expand(r, s)
        weights = weights.gather(1, keep)
        points = points.gather(1, keep[..., None].expand(r, k, 3))
        geo = geo.view(r, s, -1).gather(1, keep[..., None].expand(r, k, geo.shape[-1]))
        # where cameras are refined, their poses learn through the reconstruction branch (colour and
        # depth, and F_G), not through HHE_2's lookups: the step skips that grid's point gradient
        out = self.field.features(points.reshape(-1, 3).detach(), geo.reshape(r * k, -1))
        result.update(weights=weights, points=points)
        if "semantic_in" in out:
            sem_in = out["semantic_in"].view(r, k, -1)
            if self.semantic_rendering == "per_sample":
                per_sample = self.semantic_features(self.field.semantic(sem_in.reshape(r * k, -1)))
                result["semantic"] = composite(weights, per_sample.view(r, k, -1))
            else:  # deferred: composite the head's input, decode once per ray
                result["semantic"] = self.semantic_features(self.field.semantic(composite(weights, sem_in)))
        if "instance_in" in out:
            # without the density gradient, the contrastive loss cannot bend the geometry (and F_G,
            # which F_S decodes) to separate the masks: F_I learns on the surfaces as they are
            inst_weights = weights if self.instance_density_gradient else weights.detach()
            trunk = out["instance_in"].view(r, k, -1)
            result["instance"] = F.normalize(self._instance(self.field, inst_weights, trunk), dim=-1)
        return result

    def _instance(self, field, weights: torch.Tensor, trunk: torch.Tensor) -> torch.Tensor:
        """F_I [R, D] (unnormalised) of rays whose K samples have weights [R, K] and instance
        trunks [R, K, T], decoded by `field` (the live one or its EMA copy): per sample, then
        composited (the paper), or deferred (the trunk composited, decoded once per ray)."""
        r, k, t = trunk.shape
        if self.instance_rendering == "deferred":
            return field.instance(composite(weights, trunk))
        return composite(weights, field.instance(trunk.reshape(r * k, t)).view(r, k, -1))

    def _colour(self, dirs: torch.Tensor, geo: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """Colour [N, 3] of samples seen along dirs [N, 3] with F_G [N, G] and weights [N]: without
        gradients (whole views), only at samples weighing at least render_colour_min_weight (black
        elsewhere: what they would add to a ray is below that weight times the samples)."""
        floor = self.sampling.render_colour_min_weight
        if torch.is_grad_enabled() or floor is None:
            return self.field.colour(dirs, geo)
        keep = (weights >= floor).nonzero().squeeze(1)
        rgb = geo.new_zeros(len(geo), 3)
        rgb[keep] = self.field.colour(dirs[keep], geo[keep])
        return rgb

    def semantic_features(self, head: torch.Tensor) -> torch.Tensor:
        """F_S [N, C] of the semantic head's output [N, C], or of its codes [N, k] when coded."""
        return torch.addmm(self.code_mean, head, self.code_axes) if self.coded else head

    def rays_of(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Origins and directions [R, 3] of a batch's rays, through its frames' corrected cameras."""
        frames = batch["frame"]
        return camera_rays(
            self.intrinsics, self.ray_transform, self.camera.apply(self.poses[frames], frames), batch["uv"]
        )

    def corrected_poses(self) -> torch.Tensor:
        """[num_frames, 4, 4] every frame's camera-to-world pose with its correction."""
        frames = torch.arange(len(self.poses), device=self.poses.device)
        return self.camera.apply(self.poses, frames).detach()

    @torch.no_grad()
    def render_image(
        self, frame: int, size: tuple[int, int], chunk: int, features: bool = True
    ) -> dict[str, torch.Tensor]:
        """Render the whole view of camera `frame`: every output as [H, W, ...] (rgb and depth
        only without `features`)."""
        h, w = size
        v, u = torch.meshgrid(torch.arange(h) + 0.5, torch.arange(w) + 0.5, indexing="ij")
        uv = torch.stack([u, v], -1).reshape(-1, 2).to(self.poses)
        pieces = []
        for part in uv.split(chunk):
            frames = torch.full((len(part),), frame, device=uv.device)
            origins, dirs = self.rays_of({"frame": frames, "uv": part})
            out = self.render_rays(origins, dirs, features)
            out["rgb"] = self.appearance.apply(out["rgb"], frames)
            pieces.append({k: out[k] for k in ("rgb", "depth", "semantic", "instance") if k in out})
        return {k: torch.cat([p[k] for p in pieces]).reshape(h, w, -1).squeeze(-1).cpu() for k in pieces[0]}

    @torch.no_grad()
    def query_points(self, xyz: torch.Tensor, chunk: int) -> dict[str, torch.Tensor]:
        """The field at world points xyz [N, 3] (no rendering): semantic [N, C] and instance
        [N, D] (normalised), where the heads exist."""
        unit = self.cube.to_unit(xyz.to(self.poses))
        outside = ((unit < 0) | (unit > 1)).any(-1)
        if outside.any():
            raise ValueError(f"{int(outside.sum())} of {len(xyz)} query points lie outside the scene cube")
        pieces = []
        for part in unit.split(chunk):
            out = self.field.features(part, self.field.geometry(part)[1])
            piece = {}
            if "semantic_in" in out:
                piece["semantic"] = self.semantic_features(self.field.semantic(out["semantic_in"]))
            if "instance_in" in out:
                piece["instance"] = F.normalize(self.field.instance(out["instance_in"]), dim=-1)
            pieces.append(piece)
        return {k: torch.cat([p[k] for p in pieces]).cpu() for k in pieces[0]}

    # training --------------------------------------------------------------------------------
    def _density_at(self, unit_points: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.field.geometry(chunk)[0] for chunk in unit_points.split(65536)])

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        s = self.sampling
        if self.steps_trained % s.occupancy_every == 0:
            self.occupancy.update(self._density_at)
        origins, dirs = self.rays_of(batch)
        out = self.render_rays(origins, dirs)
        out["rgb"] = self.appearance.apply(out["rgb"], batch["frame"])
        w = self.loss_cfg
        terms = {
            "rgb": rgb_loss(out["rgb"], batch["rgb"]),
            "depth": depth_loss(out["depth"], batch["depth"], w.min_depth),
        }
        if "semantic" in out and "teacher" in batch:
            near = depth_weights(batch["depth"], w.min_depth, w.semantic_depth_power)
            terms["semantic"] = semantic_loss(out["semantic"], batch["teacher"], near)
        if "instance" in out:
            terms["contrastive"] = self._contrastive(out, batch)
        loss = sum(w.weights[k] * v for k, v in terms.items())
        if self.camera.mode != "off":
            c = self.camera_cfg
            prior = self.camera.prior(batch["frame"], c.prior_cm / 100, np.radians(c.prior_deg))
            loss = loss + c.prior_weight * prior
            self.log("train/camera_shift_cm", self.camera.delta[:, :3].detach().norm(dim=-1).mean() * 100)
        for k, v in terms.items():
            self.log(f"train/loss_{k}", v, prog_bar=k == "rgb")
        self.log("train/loss", loss)
        self.log("train/psnr", psnr(out["rgb"].detach(), batch["rgb"]), prog_bar=True)
        self.log("train/samples_per_ray", out["samples_per_ray"])
        self.log("train/rays", float(len(origins)))  # this rank's share under DDP
        return loss

    def _contrastive(self, out: dict, batch: dict) -> torch.Tensor:
        g = self.loss_cfg.group_size
        feats = out["instance"].view(-1, g, out["instance"].shape[-1])
        ids = batch["mask_id"]
        real = ids >= 0  # groups of frames with masks
        if not real.any():
            return feats.sum() * 0.0
        loss = contrastive_loss(feats[real], self.loss_cfg.temperature, self.loss_cfg.contrastive_anchors_only)
        if self.use_slow_center:
            anchors = feats[real, 0]
            with torch.no_grad():  # the EMA branch on the anchors' own samples, composited with their weights
                weights = out["weights"].view(-1, g, out["weights"].shape[-1])[real, 0]
                pts = out["points"].view(-1, g, *out["points"].shape[1:])[real, 0]
                ema_trunk = self.ema.module.instance_trunk(pts.reshape(-1, 3)).view(*pts.shape[:2], -1)
                ema_anchor = self._instance(self.ema.module, weights, ema_trunk)
            centre, seen = self.centres.lookup(ids[real])
            if seen.any():
                loss = loss + self.slow_cfg.weight * slow_center_loss(anchors[seen], centre[seen])
            all_ema = torch.zeros(len(ids), ema_anchor.shape[-1], dtype=ema_anchor.dtype, device=ema_anchor.device)
            all_ema[real] = ema_anchor
            all_ids, all_ema = self._from_every_rank(ids, all_ema)  # every rank folds in the same anchors
            self.centres.update(all_ids[all_ids >= 0], all_ema[all_ids >= 0])
        return loss

    def _from_every_rank(self, *tensors: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Each tensor [N, ...] of every DDP rank, concatenated [world * N, ...]; as is without DDP."""
        if not (torch.distributed.is_available() and torch.distributed.is_initialized()):
            return tensors
        return tuple(self.all_gather(t).flatten(0, 1) for t in tensors)

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        state = checkpoint["state_dict"]
        # checkpoints written before cameras had a ray transform all hold pinhole cameras
        state.setdefault("ray_transform", torch.eye(3))
        # and those written before per-frame corrections hold none (identity)
        for key, like in (("camera.delta", self.camera.delta), ("appearance.log_gain", self.appearance.log_gain),
                          ("appearance.offset", self.appearance.offset)):  # fmt: skip
            state.setdefault(key, torch.zeros_like(like))

    def optimizer_step(self, *args, **kwargs) -> None:
        super().optimizer_step(*args, **kwargs)
        # counted here, before the callbacks' on_train_batch_end saves checkpoints of this step
        self.steps_trained += 1
        if self.use_slow_center:
            self.ema.update(self.field)

    def configure_optimizers(self):
        # param groups: hash tables get no weight decay; the feature heads (HHE_2, F_S, F_I) may
        # learn at their own rate (feature_lr)
        groups: dict[tuple[bool, bool], list] = {}
        for name, p in self.field.named_parameters():
            table = ".grid." in name or name.endswith("table")
            feature = self.feature_lr is not None and name.split(".")[0] in self.field.FEATURE_PARTS
            groups.setdefault((table, feature), []).append(p)
        param_groups = [
            {
                "params": params,
                **({"weight_decay": 0.0} if table else {}),
                **({"lr": self.feature_lr} if feature else {}),
            }
            for (table, feature), params in groups.items()
        ]
        for part, cfg in ((self.camera, self.camera_cfg), (self.appearance, self.appearance_cfg)):
            if part.mode != "off":  # per-frame corrections at their own rate, with no decay
                param_groups.append({"params": list(part.parameters()), "lr": cfg.lr, "weight_decay": 0.0})
        optimizer = instantiate(self.hparams.model["optimizer"])(param_groups)  # partials: conf/model/pvlff.yaml
        scheduler = instantiate(self.hparams.model["scheduler"])(optimizer)
        return {
            "optimizer": optimizer,
            "lr_scheduler": {"scheduler": scheduler, "interval": "step"},
        }
