"""Milliseconds per training step on the built-in scene, and its parts at the same sizes:
hash encodings, MLPs, rendering (weights and compositing) and losses, forward and backward;
the step without slow-center; samples per ray and peak RAM.

Usage: .venv/bin/python benchmarks/train_step.py [--variants "model.semantic_code_dim=32" ...]
[--rounds 3] [--repeats 10] [--name NAME] [hydra overrides for pvlff-train ...] (default:
experiment=builtin_cpu on outputs/scenes/room-s0 with its precomputed teachers); each variant
(dotted settings, space separated) also times the whole step with those settings, side by side in
this process, interleaved: `rounds` rounds of `repeats` steps each, the median round (many short
rounds follow a machine whose speed drifts). Prints a table and writes
benchmarks/results/<NAME, default train_step>.json.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from results_file import write_result

from data_modules.frame_store import open_scene
from data_modules.ray_batches import RayBatchSampler, RaySettings
from data_modules.teacher_cache import scene_fingerprint
from pvlff.config import config_dir
from pvlff.model.build import build_module, open_teachers
from pvlff.model.field import spherical_harmonics
from pvlff.model.losses import contrastive_loss, semantic_loss
from pvlff.model.rendering import composite, render_weights, stratified_bins


def timed(fn, repeats: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats * 1000


def step_builder(overrides: list[str]):
    """The config of `overrides` on the built-in scene, and a function of a config that builds a
    module after its warm-up, its ray sampler and one whole training step (a closure over `rng`)."""
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["experiment=builtin_cpu", *overrides])
    scene = open_scene(cfg.data.reader, cfg.data.frames, cfg.data.screening)
    fp = scene_fingerprint(scene)
    features, masks = open_teachers(cfg, scene, fp)

    def training_step(cfg, rng: np.random.Generator):
        module = build_module(cfg, scene, fp, features, masks)
        sampler = RayBatchSampler(scene, features, masks, RaySettings(**cfg.data.rays), scene.split["train"], fp)
        module.log = lambda *args, **kwargs: None  # no trainer here
        module.steps_trained.fill_(cfg.model.sampling.warmup_steps)  # time the steady state, after the warm-up
        optimizer = module.configure_optimizers()["optimizer"]
        module.occupancy.update(module._density_at)

        def step():
            batch = sampler.sample(rng)
            loss = module.training_step(batch, 0)
            optimizer.zero_grad()
            loss.backward()
            module.optimizer_step(0, 0, optimizer)  # the optimizer's step, the step count and the EMA

        return module, sampler, step

    return cfg, training_step


def main(overrides: list[str], variants: list[str], name: str, rounds: int, repeats: int) -> dict:
    cfg, training_step = step_builder(overrides)
    rng = np.random.default_rng(0)
    module, sampler, step = training_step(cfg, rng)
    field = module.field
    # the step, and with each variant's settings interleaved with it (the median round)
    steps = {"step": step}
    for v in variants:
        steps[f"step, {v}"] = training_step(OmegaConf.merge(cfg, OmegaConf.from_dotlist(v.split())), rng)[2]
    by_round = {k: [] for k in steps}
    for _ in range(rounds if variants else 1):
        for k, fn in steps.items():
            by_round[k].append(timed(fn, repeats))
    parts = {k: float(np.median(v)) for k, v in by_round.items()}
    # slow-center's cost: the EMA branch on the anchors, the centres, the EMA update
    no_slow = cfg.copy()
    no_slow.model.slow_center.enabled = False
    parts["step without slow-center"] = timed(training_step(no_slow, rng)[2], repeats)
    parts["batch sampling"] = timed(lambda: sampler.sample(rng), repeats)
    rays = cfg.data.rays.images_per_step * cfg.data.rays.groups_per_image * cfg.data.rays.group_size
    s = cfg.model.sampling
    samples = s.importance_samples + s.uniform_samples
    n = rays * samples
    x = torch.rand(n, 3)
    parts["encoding HHE_1"] = timed(lambda: field.hhe_1(x).square().sum().backward(), repeats)
    feature_x = x[: rays * min(samples, s.feature_samples or samples)]  # the feature heads' samples
    if field.hhe_2 is not None:
        parts["encoding HHE_2"] = timed(lambda: field.hhe_2(feature_x).square().sum().backward(), repeats)
    enc = field.hhe_1(x).detach()
    geo = torch.randn(n, cfg.model.geo_feat_dim)
    dirs = torch.nn.functional.normalize(torch.randn(n, 3), dim=-1)
    parts["density + colour MLPs"] = timed(
        lambda: (
            field.density(enc).sum() + field.color(torch.cat([spherical_harmonics(dirs), geo], -1)).sum()
        ).backward(),
        repeats,
    )
    edges = stratified_bins(torch.zeros(rays), torch.ones(rays), samples, True)
    sigma = torch.rand(rays, samples, requires_grad=True)
    values = torch.rand(rays, samples, 3 + 8, requires_grad=True)
    parts["rendering (weights, composite)"] = timed(
        lambda: composite(render_weights(sigma, edges, torch.ones(rays)), values).sum().backward(), repeats
    )
    if field.semantic is not None:
        sem_in = torch.randn(rays, field.semantic_in_dim, requires_grad=True)
        parts["semantic head (deferred) + loss"] = timed(
            lambda: semantic_loss(
                module.semantic_features(field.semantic(sem_in)), torch.randn(rays, field.semantic_dim)
            ).backward(),
            repeats,
        )
    groups = torch.randn(rays // 16, 16, 8, requires_grad=True)
    parts["contrastive loss"] = timed(lambda: contrastive_loss(groups, 0.1, True).backward(), repeats)
    result = {
        "overrides": ["experiment=builtin_cpu", *overrides],
        "rays_per_step": rays,
        "samples_per_ray": samples,
        "feature_samples_per_ray": len(feature_x) // rays,
        "ms": {k: round(v, 1) for k, v in parts.items()},
        "rounds": {"rounds": len(by_round["step"]), "steps_each": repeats},
        "step_rounds_ms": {k: [round(x, 1) for x in v] for k, v in by_round.items()},
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }
    print(
        f"{rays} rays x {samples} samples per step ({len(feature_x) // rays} for the feature heads); "
        f"peak RSS {result['peak_rss_mb']} MB"
    )
    print(f"{'part (forward + backward)':<36}{'ms':>9}")
    for k, v in parts.items():
        print(f"{k:<36}{v:>9.1f}")
    return write_result(name, result)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--variants", nargs="*", default=[], help='e.g. "model.semantic_code_dim=32"')
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=10, help="steps a round")
    parser.add_argument("--name", default="train_step")
    args, hydra_overrides = parser.parse_known_args()
    main(hydra_overrides, args.variants, args.name, args.rounds, args.repeats)
