"""The one place where a training config meets a scene: the LightningModule of `cfg.model` for a
scene and its opened teacher caches (stages call this; a checkpoint rebuilds it by itself)."""

from __future__ import annotations

import logging

import torch
from omegaconf import DictConfig, OmegaConf

from data_modules.scene import Scene
from data_modules.teacher_cache import FeatureCache, MaskCache, open_teacher, teacher_roles
from pvlff.model.bounds import SceneCube
from pvlff.model.module import PanopticFieldModule

log = logging.getLogger(__name__)


def build_module(
    cfg: DictConfig, scene: Scene, fingerprint: str, features: FeatureCache | None, masks: MaskCache | None
) -> PanopticFieldModule:
    """The module of `cfg` (a train config) for the training views of `scene`."""
    m = cfg.model
    cube = SceneCube.of_scene(scene, scene.split["train"], m.cube_scale, m.bounds_pixel_stride)
    model = OmegaConf.to_container(m, resolve=True)
    code, k = None, m.semantic_code_dim
    if k is not None and features is not None and k >= features.shape[2]:
        log.info("semantic code of %d: not narrower than the teacher's %d, its features rendered", k, features.shape[2])
        model["semantic_code_dim"] = k = None
    if k is not None and features is not None:
        fitted = features.code()
        code = torch.from_numpy(fitted.mean), torch.from_numpy(fitted.axes[:k])
        log.info(
            "semantic code: %d of %d axes, %.1f%% of the teacher's variance",
            k,
            features.shape[2],
            100 * fitted.explained(k),
        )
    return PanopticFieldModule(
        model=model,
        cube_centre=[float(c) for c in cube.centre],
        cube_half=cube.half,
        semantic_dim=features.shape[2] if features is not None else 0,
        num_masks=int(sum(masks.meta["masks_per_frame"])) if masks is not None else 0,
        num_frames=scene.num_frames,
        scene_fingerprint=fingerprint,
        intrinsics=torch.from_numpy(scene.intrinsics),
        ray_transform=torch.from_numpy(scene.ray_transform),
        poses=torch.from_numpy(scene.poses),
        semantic_code=code,
    )


def open_teachers(cfg: DictConfig, scene: Scene, fingerprint: str) -> tuple[FeatureCache | None, MaskCache | None]:
    """The cache entries a train config reads: the semantic teacher's features and the mask
    teacher's masks (None where there is no such teacher, or the run reads none)."""
    opened = {
        # run configs saved before the option existed read full-width entries
        role: open_teacher(
            cfg.cache_root, cfg.teacher.get(role), role, scene, fingerprint, cfg.get("vl_cache_code_dim")
        )
        for role in teacher_roles(cfg)
    }
    return opened["vl"], opened.get("instance")
