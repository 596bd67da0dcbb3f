"""Fitting a field: build it for a scene and its teacher caches, train it, and score the
held-out views."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import lightning as L
import numpy as np
from hydra.utils import instantiate
from lightning.pytorch.accelerators import CPUAccelerator
from lightning.pytorch.loggers import WandbLogger
from lightning.pytorch.plugins.environments import SLURMEnvironment
from omegaconf import DictConfig, OmegaConf

from data_modules.atomic import atomic_file
from data_modules.frame_store import open_scene
from data_modules.ray_batches import RayBatchSampler, RayDataModule, RaySettings
from data_modules.scene import Scene
from data_modules.teacher_cache import scene_fingerprint
from pvlff.config import compose_stage, instantiate_group
from pvlff.inference.reconstruction import reconstruction_scores
from pvlff.model.build import build_module, open_teachers
from pvlff.model.module import PanopticFieldModule
from pvlff.runs import previous_run
from pvlff.teachers.precompute import compute_missing_teachers
from pvlff.training.checkpoint_io import AtomicCheckpointIO
from pvlff.training.progress import StepProgressBar
from pvlff.viz.metrics_table import reconstruction_line

log = logging.getLogger(__name__)


def held_out_scores(module: PanopticFieldModule, scene: Scene, chunk: int, most: int | None) -> dict:
    """Mean PSNR (dB) and depth error (m; None without depth) over the scene's test views, or over
    `most` of them evenly spaced."""
    module.eval()
    frames = scene.split["test"]
    if most is not None and len(frames) > most:
        frames = frames[np.linspace(0, len(frames) - 1, most).round().astype(int)]
    renders = (module.render_image(int(f), scene.image_size, chunk, features=False) for f in frames)
    return reconstruction_scores(scene, frames, renders)


def finish_loggers(trainer: L.Trainer, scores: dict) -> None:
    """The held-out (and evaluation) scores to every logger, then close wandb runs: wandb's service
    writes a run's file (config, history, summary) when the run finishes, completing it just after
    `finish()` returns, and at the latest when the process exits."""
    flat = {f"heldout/{k}": v for k, v in scores.items() if isinstance(v, int | float)}
    flat.update({f"eval/{k}": v for k, v in scores.get("eval", {}).items() if isinstance(v, int | float)})
    for logger in trainer.loggers:
        logger.log_metrics(flat, step=trainer.global_step)
        logger.save()
        if isinstance(logger, WandbLogger):
            logger.experiment.finish()


def run_settings(cfg: DictConfig) -> dict:
    """The resolved settings of a run that dashboards show: data, teachers, model, seed, steps."""
    keys = ("data", "teacher", "model", "seed")
    settings = {
        k: OmegaConf.to_container(cfg[k], resolve=True) if OmegaConf.is_config(cfg[k]) else cfg[k] for k in keys
    }
    settings["max_steps"] = cfg.trainer.max_steps
    return settings


def eval_config(run: Path, overrides: list[str]) -> DictConfig:
    """The pvlff-eval config of evaluate_after for `run`, composed when training starts: the
    evaluation runs with the settings (and conf/ files) of that moment, as the code it runs is."""
    return compose_stage("eval", [f"run_dir={run}", f"output_dir={run / 'eval'}", *overrides])


def evaluate_run(run: Path, cfg: DictConfig) -> dict:
    """pvlff-eval (`cfg` of eval_config) of a finished run, written into <run>/eval/."""
    from pvlff.inference.evaluation import evaluate

    saved = run / ".hydra" / "config.yaml"
    if not saved.is_file():
        raise FileNotFoundError(f"{saved}: evaluate_after needs the run's saved config (run pvlff-train)")
    return evaluate(cfg)


def trainer_plugins() -> list:
    """Checkpoints written whole or not at all; under submitit on SLURM, submitit requeues the
    job: Lightning's own requeue stays off."""
    if os.environ.get("SUBMITIT_EXECUTOR") == "slurm":
        return [AtomicCheckpointIO(), SLURMEnvironment(auto_requeue=False)]
    return [AtomicCheckpointIO()]


def train(cfg: DictConfig) -> dict:
    """Fit the field of `cfg` and return its held-out scores (also written to metrics.json; empty on
    DDP ranks other than the first)."""
    settings = {**run_settings(cfg), "evaluate_after": cfg.evaluate_after, "eval": list(cfg.eval_overrides)}
    done, ckpt_path, resumed_step = previous_run(cfg, settings)
    if done is not None:
        return done
    root = Path(cfg.trainer.default_root_dir)
    evaluation_cfg = eval_config(root, list(cfg.eval_overrides)) if cfg.evaluate_after else None
    L.seed_everything(cfg.seed, workers=True)
    scene: Scene = open_scene(cfg.data.reader, cfg.data.frames, cfg.data.screening)
    if not scene.depth.any():
        log.warning("scene %s has no depth: the depth loss is off, the geometry comes from colour alone", scene.name)
    fingerprint = scene_fingerprint(scene)
    if cfg.teacher_caches.compute_missing:
        compute_missing_teachers(cfg, scene, fingerprint)
    features, masks = open_teachers(cfg, scene, fingerprint)
    module = build_module(cfg, scene, fingerprint, features, masks)
    sampler = RayBatchSampler(scene, features, masks, RaySettings(**cfg.data.rays), scene.split["train"], fingerprint)
    loggers = instantiate_group(cfg.get("logger"))
    for logger in loggers:
        if hasattr(logger, "continue_from"):  # ours: records of a run resumed in place go on, others start afresh
            logger.continue_from(resumed_step)
    callbacks = instantiate_group(cfg.get("callbacks"))
    if cfg.trainer.enable_progress_bar:  # Lightning refuses a bar among the callbacks of a run without one
        callbacks.append(StepProgressBar())
    trainer = instantiate(
        cfg.trainer,
        logger=loggers or False,
        callbacks=callbacks,
        plugins=trainer_plugins(),
    )
    for logger in trainer.loggers:  # the settings that define the run, on every dashboard
        logger.log_hyperparams(run_settings(cfg))
    if trainer.precision != "32-true" and isinstance(trainer.accelerator, CPUAccelerator):
        raise ValueError(
            f"trainer.precision={trainer.precision} is for CUDA; on CPU the field trains in fp32 (32-true)"
        )
    # a checkpoint resumed from loads tensors and plain values only: one from elsewhere cannot run code
    datamodule = RayDataModule(sampler, cfg.data.num_workers, cfg.seed)
    trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt_path, weights_only=True)
    if not trainer.is_global_zero:  # the first DDP rank scores and writes
        return {}
    out = Path(trainer.default_root_dir) / "metrics.json"
    evaluation = evaluate_run(out.parent, evaluation_cfg) if evaluation_cfg is not None else None
    if evaluation is not None and evaluation["settings"]["views"] == "test":
        # pvlff-eval rendered the held-out views of the last checkpoint as held_out_scores would
        # (the same samples, bit for bit): its PSNR and depth error are theirs, without a second pass
        scores = dict(evaluation["reconstruction"])
    else:
        scores = held_out_scores(module, scene, cfg.chunk, cfg.heldout_views)
    scores["steps"] = int(trainer.global_step)
    if evaluation is not None:
        scores["eval"] = evaluation
    with atomic_file(out) as tmp:  # last: a folder with metrics.json (and eval/ where asked) holds a finished run
        tmp.write_text(json.dumps({k: v for k, v in scores.items() if k != "eval"}, indent=1))
    finish_loggers(trainer, scores)
    log.info("held out, %s after %d steps (%s)", reconstruction_line(scores, "test"), scores["steps"], out)
    return scores
