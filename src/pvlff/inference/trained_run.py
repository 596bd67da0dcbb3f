"""A trained run opened for inference: its config, its scene, its field (checked against both)
and its teacher caches."""

from __future__ import annotations

import logging
import pickle
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from data_modules.frame_store import open_scene
from data_modules.scene import Scene
from data_modules.teacher_cache import scene_fingerprint
from pvlff.model.build import open_teachers
from pvlff.model.module import PanopticFieldModule
from pvlff.runs import run_folder

log = logging.getLogger(__name__)


class CheckpointError(ValueError):
    """A checkpoint that does not belong to the run's scene or configuration."""


def train_overrides(run: Path) -> list[str] | None:
    """The command-line overrides of a pvlff-train run (what its experiment changed)."""
    path = run / ".hydra" / "overrides.yaml"
    return [str(o) for o in OmegaConf.load(path)] if path.is_file() else None


def load_field(run: Path, checkpoint: str) -> tuple[DictConfig, Scene, PanopticFieldModule, dict]:
    """The run's training config, scene, the module its checkpoint rebuilds, and the teacher caches
    (for the 2D baseline)."""
    train_cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
    ckpt_path = Path(checkpoint) if Path(checkpoint).is_absolute() else run / "checkpoints" / checkpoint
    if not ckpt_path.is_file():
        raise FileNotFoundError(f"{ckpt_path}: no such checkpoint")
    # frames and screening: null in runs older than the store and the screening
    scene: Scene = open_scene(train_cfg.data.reader, train_cfg.data.get("frames"), train_cfg.data.get("screening"))
    fingerprint = scene_fingerprint(scene)
    try:
        # tensors and plain values only: a checkpoint from elsewhere cannot run code when loaded
        module = PanopticFieldModule.load_from_checkpoint(ckpt_path, map_location="cpu", weights_only=True)
    except (RuntimeError, KeyError, TypeError, pickle.UnpicklingError) as err:
        raise CheckpointError(f"{ckpt_path}: not a checkpoint of this version of pvlff-train: {err}") from err
    if module.scene_fingerprint != fingerprint:
        raise CheckpointError(f"{ckpt_path}: trained on another scene (or another version of {scene.name!r})")
    module.eval()
    features, masks = open_teachers(train_cfg, scene, fingerprint)
    return train_cfg, scene, module, {"vl": features, "instance": masks, "checkpoint": ckpt_path}


def open_run(cfg: DictConfig) -> tuple[Path, DictConfig, Scene, PanopticFieldModule, dict]:
    """The run of `cfg.run_dir` (a folder, a .ckpt or latest) and `load_field` of its checkpoint."""
    run = run_folder(cfg.run_dir, Path(cfg.train_dir))
    checkpoint = str(Path(cfg.run_dir).resolve()) if cfg.run_dir.endswith(".ckpt") else cfg.checkpoint
    return (run, *load_field(run, checkpoint))


def check_views_in_bounds(module: PanopticFieldModule, scene: Scene, frames: np.ndarray) -> None:
    centres = module.cube.to_unit(torch.from_numpy(scene.poses[frames, :3, 3]).float())
    outside = ((centres < 0) | (centres > 1)).any(-1).numpy()
    if outside.any():
        names = [scene.frame_ids[i] for i in frames[outside]]
        raise ValueError(f"views {names} of {scene.name!r} lie outside the scene bounds of the field")
