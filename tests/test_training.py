"""Training: losses go down, resuming continues the same schedule, every Table III row trains."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal as signal_module
import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch
from lightning import Callback

from conftest import TINY, assert_same_weights, training_config
from data_modules.camera import pixel_rays
from data_modules.ray_batches import RayBatchSampler, RaySettings
from data_modules.teacher_cache import CacheError, scene_fingerprint
from pvlff.model.build import build_module, open_teachers
from pvlff.model.module import PanopticFieldModule
from pvlff.training.fit import train
from pvlff.training.preemption import Preempted

ROWS = sorted(p.stem for p in (Path(__file__).parents[1] / "conf" / "ablation").glob("*.yaml"))


def _logged(out: Path) -> dict[str, list[float]]:
    rows = list(csv.DictReader(open(out / "csv" / "metrics.csv")))
    keys = [k for k in rows[0] if k.startswith("train/loss_")]
    return {k: [float(r[k]) for r in rows if r[k]] for k in keys}


def test_a_short_training_lowers_every_loss(small_scene_dir, cache_root, tmp_path):
    scores = train(training_config(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=80"]))
    logged = _logged(tmp_path)
    assert set(logged) == {"train/loss_rgb", "train/loss_depth", "train/loss_semantic", "train/loss_contrastive"}
    for name, values in logged.items():
        first, last = sum(values[:10]) / 10, sum(values[-10:]) / 10
        assert last < first, f"{name}: {first:.4f} -> {last:.4f}"
    assert scores["steps"] == 80 and scores["psnr"] > 10 and (tmp_path / "metrics.json").is_file()
    panel = plt.imread(tmp_path / "panels" / "step-000080.png")
    assert panel.shape[1] > 3 * panel.shape[0] and panel.std() > 0.05  # five pictures side by side
    rows = list(csv.DictReader(open(tmp_path / "csv" / "metrics.csv")))
    assert [float(r["val/psnr"]) for r in rows if r.get("val/psnr")]
    # every logging interval's step time and the peak memory reach the dashboards
    step_ms = [float(r["train/step_ms"]) for r in rows if r.get("train/step_ms")]
    peak = [float(r["train/peak_memory_mb"]) for r in rows if r.get("train/peak_memory_mb")]
    assert len(step_ms) >= 79 and all(0 < ms < 60_000 for ms in step_ms)
    assert peak == sorted(peak) and peak[0] > 100  # a peak only grows; the process holds torch at least


def test_feature_heads_read_the_samples_of_highest_weight(small_scene_dir, cache_root, tmp_path, small_scene):
    def render(feature_samples, heads=True):
        cfg = training_config(
            small_scene_dir, cache_root, tmp_path, [f"model.sampling.feature_samples={feature_samples}"]
        )
        torch.manual_seed(0)
        fp = scene_fingerprint(small_scene)
        module = build_module(cfg, small_scene, fp, *open_teachers(cfg, small_scene, fp))
        module.eval()
        uv = torch.rand(50, 2) * torch.tensor(small_scene.image_size[::-1], dtype=torch.float32)
        with torch.no_grad():
            rays = module.rays_of({"frame": torch.zeros(50, dtype=torch.long), "uv": uv})
            return module.render_rays(*rays, features=heads)

    every, top, same = render("null"), render(4), render(24)  # 24 = the dense samples per ray
    assert every["weights"].shape == (50, 24) and top["weights"].shape == (50, 4)
    torch.testing.assert_close(top["weights"], every["weights"].topk(4, dim=-1).values)
    torch.testing.assert_close(top["rgb"], every["rgb"])  # colour and depth still see every sample
    for key in ("semantic", "instance"):
        torch.testing.assert_close(same[key], every[key])
        assert top[key].shape == every[key].shape and not torch.equal(top[key], every[key])
    torch.testing.assert_close(top["instance"].norm(dim=-1), torch.ones(50))
    plain = render("null", heads=False)  # held-out PSNR needs colour and depth only
    assert not {"semantic", "instance", "weights"} & set(plain)
    for key in ("rgb", "depth"):
        torch.testing.assert_close(plain[key], every[key])


def test_a_deferred_instance_head_decodes_the_composited_trunk(small_scene_dir, cache_root, tmp_path, small_scene):
    fp = scene_fingerprint(small_scene)

    def module_of(rendering):
        cfg = training_config(small_scene_dir, cache_root, tmp_path, [f"model.instance_rendering={rendering}"])
        torch.manual_seed(0)
        teachers = open_teachers(cfg, small_scene, fp)
        return build_module(cfg, small_scene, fp, *teachers), cfg, teachers

    uv = torch.rand(40, 2) * torch.tensor(small_scene.image_size[::-1], dtype=torch.float32)
    frame = {"frame": torch.zeros(40, dtype=torch.long), "uv": uv}
    out = {}
    for rendering in ("per_sample", "deferred"):
        module = module_of(rendering)[0].eval()
        with torch.no_grad():
            out[rendering] = module.render_rays(*module.rays_of(frame))
            trunk = module.field.instance_trunk(out[rendering]["points"].reshape(-1, 3)).view(
                40, -1, module.field.hhe_2.out_dim
            )
            composited = (out[rendering]["weights"][..., None] * trunk).sum(1)
            per_sample = module.field.instance(trunk.flatten(0, 1)).view(40, trunk.shape[1], -1)
        by_hand = {
            "deferred": module.field.instance(composited),
            "per_sample": (out[rendering]["weights"][..., None] * per_sample).sum(1),
        }[rendering]
        torch.testing.assert_close(out[rendering]["instance"], torch.nn.functional.normalize(by_hand, dim=-1))
    torch.testing.assert_close(out["deferred"]["rgb"], out["per_sample"]["rgb"])  # only F_I differs
    assert not torch.allclose(out["deferred"]["instance"], out["per_sample"]["instance"])
    # slow-center's EMA branch decodes its anchors the same way: a row a ray, or a row a sample
    for rendering in ("per_sample", "deferred"):
        module, cfg, (features, masks) = module_of(rendering)
        module.train().log = lambda *args, **kwargs: None  # no trainer here
        sampler = RayBatchSampler(
            small_scene, features, masks, RaySettings(**cfg.data.rays), small_scene.split["train"], fp
        )
        rows = []
        module.ema.module.instance.register_forward_hook(
            lambda head, args, result, seen=rows: seen.append(len(args[0]))
        )
        batch = sampler.sample(np.random.default_rng(0))
        module.training_step(batch, 0)
        dense = module.sampling.dense_samples  # the warm-up's samples per ray
        k = min(dense, module.sampling.feature_samples or dense)
        anchors = int((batch["mask_id"] >= 0).sum())
        assert rows == [anchors if rendering == "deferred" else anchors * k]


def test_an_unknown_feature_rendering_is_refused(small_scene_dir, cache_root, tmp_path, small_scene):
    cfg = training_config(small_scene_dir, cache_root, tmp_path, ["model.instance_rendering=bogus"])
    fp = scene_fingerprint(small_scene)
    with pytest.raises(ValueError, match="instance_rendering must be per_sample or deferred, got 'bogus'"):
        build_module(cfg, small_scene, fp, *open_teachers(cfg, small_scene, fp))


def test_resume_continues_the_same_schedule(small_scene_dir, cache_root, tmp_path):
    common = ["trainer.max_steps=12", "model.scheduler.step_size=5", "callbacks.checkpoint.every_n_train_steps=6"]
    train(training_config(small_scene_dir, cache_root, tmp_path / "whole", common))
    whole = torch.load(tmp_path / "whole" / "checkpoints" / "last.ckpt", weights_only=False)
    half = tmp_path / "whole" / "checkpoints" / "step-6.ckpt"
    assert half.is_file()
    train(training_config(small_scene_dir, cache_root, tmp_path / "resumed", [*common, f"ckpt_path={half}"]))
    resumed = torch.load(tmp_path / "resumed" / "checkpoints" / "last.ckpt", weights_only=False)
    assert resumed["global_step"] == whole["global_step"] == 12
    assert int(resumed["state_dict"]["steps_trained"]) == int(whole["state_dict"]["steps_trained"]) == 12
    lr = [c["optimizer_states"][0]["param_groups"][0]["lr"] for c in (whole, resumed)]
    assert lr[0] == lr[1] == pytest.approx(5e-3 * 0.5**2)  # halved at steps 5 and 10
    assert resumed["lr_schedulers"][0]["last_epoch"] == whole["lr_schedulers"][0]["last_epoch"]
    assert_same_weights(*(tmp_path / run / "checkpoints" / "last.ckpt" for run in ("whole", "resumed")))


def test_the_progress_bar_counts_steps_of_max_steps_a_resumed_run_from_where_it_resumed(
    small_scene_dir, cache_root, tmp_path, monkeypatch
):
    from pvlff.training.progress import StepProgressBar

    shown, real_update = [], StepProgressBar._update

    def recording_update(self, bar_id, current):
        shown.append((current, self.total_train_batches, self._get_train_description(0)))
        real_update(self, bar_id, current)

    common = ["trainer.max_steps=8", "callbacks.checkpoint.every_n_train_steps=4"]
    train(training_config(small_scene_dir, cache_root, tmp_path / "first", common))
    monkeypatch.setattr(StepProgressBar, "_update", recording_update)
    resume = f"ckpt_path={tmp_path / 'first' / 'checkpoints' / 'step-4.ckpt'}"
    train(
        training_config(
            small_scene_dir, cache_root, tmp_path / "resumed", [*common, resume, "trainer.enable_progress_bar=true"]
        )
    )
    assert [s for s in shown if s[0] is not None] == [(step, 8, "Steps") for step in (5, 6, 7, 8)]


@pytest.fixture
def saves(monkeypatch) -> list[tuple[str, int]]:
    """(file name, step) of every checkpoint written from here on, in order."""
    from pvlff.training.checkpoint_io import AtomicCheckpointIO

    written, real_save = [], AtomicCheckpointIO.save_checkpoint

    def recording_save(self, checkpoint, path, storage_options=None):
        written.append((Path(path).name, checkpoint["global_step"]))
        real_save(self, checkpoint, path, storage_options)

    monkeypatch.setattr(AtomicCheckpointIO, "save_checkpoint", recording_save)
    return written


@pytest.mark.parametrize(("every_minutes", "saved_steps"), [("1e-9", [1, 2, 3, 4, 5]), ("null", [])])
def test_last_checkpoint_is_saved_every_few_minutes_of_training(
    small_scene_dir, cache_root, tmp_path, saves, every_minutes, saved_steps
):
    settings = [
        "trainer.max_steps=6",
        "callbacks.checkpoint.every_n_train_steps=100",
        "callbacks.panel.every_n_steps=100",
    ]
    settings.append(f"callbacks.checkpoint.every_minutes={every_minutes}")
    train(training_config(small_scene_dir, cache_root, tmp_path, settings))
    assert [s for _, s in saves if s < 6] == saved_steps  # before the end, which saves step 6 as it always did


def test_time_and_step_checkpoints_share_one_last_ckpt(small_scene_dir, cache_root, tmp_path, saves):
    settings = [
        "trainer.max_steps=7",
        "callbacks.checkpoint.every_n_train_steps=3",
        "callbacks.panel.every_n_steps=100",
    ]
    train(
        training_config(small_scene_dir, cache_root, tmp_path, [*settings, "callbacks.checkpoint.every_minutes=1e-9"])
    )
    # a step's checkpoint after a time-bounded save moves last.ckpt too (not a last-v1.ckpt beside it)
    assert sorted(p.name for p in (tmp_path / "checkpoints").glob("*.ckpt")) == [
        "last.ckpt",
        "step-3.ckpt",
        "step-6.ckpt",
        "step-7.ckpt",
    ]
    last = [step for name, step in saves if name == "last.ckpt"]
    assert last == sorted(last) and {3, 6, 7} <= set(last)


class SignalAtStep(Callback):
    """Sends this process `signal` at the end of step `step` (what a cluster does on preemption)."""

    def __init__(self, step: int, signal: str):
        self.step, self.signal = step, getattr(signal_module, signal)

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        if trainer.global_step == self.step:
            os.kill(os.getpid(), self.signal)


@pytest.mark.parametrize("sent", ["SIGTERM", "SIGUSR1"])
def test_a_preempted_run_saves_stops_and_resumes_where_it_stopped(small_scene_dir, cache_root, tmp_path, sent):
    before = signal_module.getsignal(signal_module.SIGTERM)
    settings = ["trainer.max_steps=8", "callbacks.checkpoint.every_n_train_steps=100"]
    settings.append("callbacks.checkpoint.every_minutes=null")
    kill = [f"+callbacks.kill._target_={__name__}.SignalAtStep", "+callbacks.kill.step=3"]
    kill.append(f"+callbacks.kill.signal={sent}")
    with pytest.raises(Preempted, match=rf"{sent} at step 4: saved .*last\.ckpt; run the same command again"):
        train(training_config(small_scene_dir, cache_root, tmp_path, [*settings, *kill]))
    assert signal_module.getsignal(signal_module.SIGTERM) == before  # the handlers are given back
    assert torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)["global_step"] == 4
    assert not (tmp_path / "metrics.json").exists()  # not finished: a sweep started again runs it
    scores = train(training_config(small_scene_dir, cache_root, tmp_path, settings))
    assert scores["steps"] == 8 and (tmp_path / "metrics.json").is_file()
    train(training_config(small_scene_dir, cache_root, tmp_path / "straight", settings))
    assert_same_weights(tmp_path / "checkpoints" / "last.ckpt", tmp_path / "straight" / "checkpoints" / "last.ckpt")


class _Payload:
    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):  # unpickling it opens (creates) the file: code run by loading
        return (open, (self.path, "w"))


def test_resuming_from_a_checkpoint_that_would_run_code_is_refused(small_scene_dir, cache_root, tmp_path):
    train(training_config(small_scene_dir, cache_root, tmp_path / "first", ["trainer.max_steps=2"]))
    ckpt = torch.load(tmp_path / "first" / "checkpoints" / "last.ckpt", weights_only=False)
    ckpt["hyper_parameters"]["payload"] = _Payload(tmp_path / "ran")
    torch.save(ckpt, tmp_path / "pickled.ckpt")
    with pytest.raises(Exception, match="Weights only load failed"):
        train(
            training_config(
                small_scene_dir,
                cache_root,
                tmp_path / "second",
                ["trainer.max_steps=4", f"ckpt_path={tmp_path / 'pickled.ckpt'}"],
            )
        )
    assert not (tmp_path / "ran").exists()


def test_the_last_step_is_checkpointed_when_it_is_not_a_multiple_of_the_interval(small_scene_dir, cache_root, tmp_path):
    train(
        training_config(
            small_scene_dir,
            cache_root,
            tmp_path,
            ["trainer.max_steps=7", "callbacks.checkpoint.every_n_train_steps=5", "callbacks.panel.every_n_steps=7"],
        )
    )
    saved = sorted(p.name for p in (tmp_path / "checkpoints").glob("*.ckpt"))
    assert saved == ["last.ckpt", "step-5.ckpt", "step-7.ckpt"]
    last = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)
    # the module's own step count (warm-up, occupancy cadence) is saved with the step it belongs to
    assert last["global_step"] == 7 and int(last["state_dict"]["steps_trained"]) == 7
    middle = torch.load(tmp_path / "checkpoints" / "step-5.ckpt", weights_only=False)
    assert middle["global_step"] == 5 and int(middle["state_dict"]["steps_trained"]) == 5
    # the panel of the last step is rendered once, though it is both a panel step and the end
    rows = list(csv.DictReader(open(tmp_path / "csv" / "metrics.csv")))
    assert [r["step"] for r in rows if r.get("val/psnr")] == ["7"]


# What each Table III row builds, written out here (not read from its config): feature HHE,
# instance head, semantic channels (MiniLM 384, the DINO stand-in 64, none), F_S decoded from
# HHE_2's trunk rather than F_G, slow-center's EMA branch.
ROW_FIELDS = {
    "1_semantic_on_reconstruction": (False, False, 384, False, False),
    "2_instance_feature": (False, True, 384, False, True),
    "3_feature_hhe": (True, True, 384, True, True),
    "4_no_semantic_teacher": (True, True, 0, False, True),
    "5_dino_teacher": (True, True, 64, True, True),
    "6_no_slow_center": (True, True, 384, False, False),
    "7_full": (True, True, 384, False, True),
}


@pytest.mark.parametrize("row", ROWS)
def test_every_table_iii_row_trains(small_scene_dir, cache_root, tmp_path, row):
    scores = train(training_config(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=8", f"ablation={row}"]))
    assert scores["steps"] == 8
    logged = _logged(tmp_path)
    assert ("train/loss_semantic" in logged) == (row not in ("4_no_semantic_teacher",))
    assert ("train/loss_contrastive" in logged) == (row != "1_semantic_on_reconstruction")
    module = PanopticFieldModule.load_from_checkpoint(tmp_path / "checkpoints" / "last.ckpt", map_location="cpu")
    field = module.field
    feature_hhe, instance, semantic_dim, semantic_on_hhe_2, slow_center = ROW_FIELDS[row]
    assert (field.hhe_2 is not None) == feature_hhe
    assert (field.instance is not None) == instance
    assert field.semantic_dim == semantic_dim and (field.semantic is not None) == (semantic_dim > 0)
    if semantic_dim:
        assert field.semantic[0].in_features == (field.hhe_2.out_dim if semantic_on_hhe_2 else field.geo_feat_dim)
    if instance:  # F_I always reads the feature trunk: HHE_2 where it exists, else F_G
        assert field.instance[0].in_features == (field.hhe_2.out_dim if feature_hhe else field.geo_feat_dim)
    assert any(k.startswith("ema.") for k in module.state_dict()) == slow_center == module.use_slow_center


def run_console_script(small_scene_dir, cache_root, outputs: Path, extra: list[str]):
    """pvlff-train as a user runs it; returns its run folder and the finished process."""
    cli = Path(sys.executable).parent / "pvlff-train"
    args = [f"data.reader.path={small_scene_dir}", f"cache_root={cache_root}", *TINY, *extra]
    env = {**os.environ, "PVLFF_OUTPUTS": str(outputs)}
    result = subprocess.run([str(cli), *args], env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    (run,) = (outputs / "train" / "runs").iterdir()
    return run, result


def test_console_script_trains_into_its_hydra_run_folder(small_scene_dir, cache_root, tmp_path):
    run, _ = run_console_script(small_scene_dir, cache_root, tmp_path / "outputs", ["trainer.max_steps=4"])
    assert (run / "checkpoints" / "last.ckpt").is_file() and (run / "csv" / "metrics.csv").is_file()
    assert json.loads((run / "metrics.json").read_text())["steps"] == 4


@pytest.mark.slow
def test_ddp_on_two_cpu_processes_splits_the_rays_of_a_step(small_scene_dir, cache_root, tmp_path):
    ddp = ["trainer.max_steps=6", "trainer.strategy=ddp", "trainer.devices=2", "trainer.accelerator=cpu"]
    run, result = run_console_script(small_scene_dir, cache_root, tmp_path / "outputs", ddp)
    assert "MEMBER: 2/2" in result.stdout + result.stderr  # Lightning started a second rank
    rays = {float(r["train/rays"]) for r in csv.DictReader(open(run / "csv" / "metrics.csv")) if r.get("train/rays")}
    assert rays == {2 * 8 * 16 / 2}  # images_per_step=2 x 8 groups x 16 rays, half on each rank
    ckpt = torch.load(run / "checkpoints" / "last.ckpt", weights_only=False)
    assert ckpt["global_step"] == 6 and json.loads((run / "metrics.json").read_text())["steps"] == 6


def test_mixed_precision_is_refused_on_cpu(small_scene_dir, cache_root, tmp_path):
    cfg = training_config(
        small_scene_dir, cache_root, tmp_path, ["trainer.accelerator=cpu", "trainer.precision=bf16-mixed"]
    )
    with pytest.raises(ValueError, match="is for CUDA; on CPU the field trains in fp32"):
        train(cfg)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="bf16 autocast is for CUDA; this machine has no GPU")
def test_a_short_bf16_training_on_cuda_lowers_the_colour_loss(small_scene_dir, cache_root, tmp_path):
    scores = train(training_config(small_scene_dir, cache_root, tmp_path, ["trainer=gpu", "trainer.max_steps=60"]))
    logged = _logged(tmp_path)["train/loss_rgb"]
    assert scores["steps"] == 60 and sum(logged[-10:]) < sum(logged[:10])


def test_lightning_leaves_slurm_requeueing_to_submitit(monkeypatch):
    from lightning.pytorch.plugins.environments import SLURMEnvironment

    from pvlff.training.checkpoint_io import AtomicCheckpointIO
    from pvlff.training.fit import trainer_plugins

    monkeypatch.delenv("SUBMITIT_EXECUTOR", raising=False)
    assert [type(p) for p in trainer_plugins()] == [AtomicCheckpointIO]
    monkeypatch.setenv("SUBMITIT_EXECUTOR", "slurm")
    _, plugin = trainer_plugins()
    assert isinstance(plugin, SLURMEnvironment) and plugin.auto_requeue is False


def test_feature_heads_learn_at_their_own_rate_and_tables_without_weight_decay(
    small_scene_dir, cache_root, tmp_path, small_scene
):
    cfg = training_config(small_scene_dir, cache_root, tmp_path, ["model.feature_lr=1e-3"])
    fp = scene_fingerprint(small_scene)
    module = build_module(cfg, small_scene, fp, *open_teachers(cfg, small_scene, fp))
    optimizer = module.configure_optimizers()["optimizer"]
    group_of = {id(p): g for g in optimizer.param_groups for p in g["params"]}
    for name, p in module.field.named_parameters():
        group = group_of[id(p)]
        feature = name.split(".")[0] in ("hhe_2", "semantic", "instance")
        assert group["lr"] == (1e-3 if feature else cfg.model.optimizer.lr), name
        assert group["weight_decay"] == (0.0 if name.endswith("table") else cfg.model.optimizer.weight_decay), name
    assert len(group_of) == len(list(module.field.parameters()))


@pytest.mark.parametrize(("override", "group"), [("+model.sampling.probs=64", "model.sampling"),
                                                 ("~model.losses.temperature", "model.losses")])  # fmt: skip
def test_typed_settings_name_a_key_that_does_not_fit(
    small_scene_dir, cache_root, tmp_path, small_scene, override, group
):
    cfg = training_config(small_scene_dir, cache_root, tmp_path, [override])
    fp = scene_fingerprint(small_scene)
    with pytest.raises(ValueError, match=rf"{group}: unknown keys \[('probs')?\], missing keys \[('temperature')?\]"):
        build_module(cfg, small_scene, fp, *open_teachers(cfg, small_scene, fp))


def test_a_checkpoint_alone_rebuilds_the_module(small_scene_dir, cache_root, tmp_path):
    train(training_config(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=3"]))
    saved = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)
    assert set(saved["hyper_parameters"]) >= {"model", "cube_centre", "cube_half", "semantic_dim", "num_frames"}
    module = PanopticFieldModule.load_from_checkpoint(tmp_path / "checkpoints" / "last.ckpt", map_location="cpu")
    for name, value in module.state_dict().items():
        torch.testing.assert_close(value, saved["state_dict"][name], rtol=0, atol=0)
    assert int(module.steps_trained) == 3 and module.poses.abs().sum() > 0  # cameras come from the state dict


def test_rays_go_through_the_scenes_camera_and_older_checkpoints_are_pinholes(
    small_scene_dir, cache_root, tmp_path, small_scene
):
    tilt_shift = np.array([[1.0, 0.0, 0.12], [0.0, 1.0, -0.08], [0.03, -0.05, 1.0]])
    scene = dataclasses.replace(small_scene, ray_transform=tilt_shift)
    cfg = training_config(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=2"])
    fp = scene_fingerprint(scene)
    module = build_module(cfg, scene, fp, *open_teachers(cfg, scene, fp))
    h, w = scene.image_size
    v, u = np.mgrid[0:h, 0:w]
    uv = torch.tensor(np.stack([u + 0.5, v + 0.5], -1).reshape(-1, 2), dtype=torch.float32)
    origins, dirs = module.rays_of({"frame": torch.full((h * w,), 5), "uv": uv})
    expected_o, expected_d = pixel_rays(scene.intrinsics, tilt_shift, scene.poses[5], h, w)
    torch.testing.assert_close(dirs, torch.tensor(expected_d.reshape(-1, 3), dtype=torch.float32))
    torch.testing.assert_close(origins, torch.tensor(expected_o.reshape(-1, 3), dtype=torch.float32))

    train(cfg)
    saved = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)
    assert torch.equal(saved["state_dict"]["ray_transform"], torch.eye(3))  # the built-in camera
    del saved["state_dict"]["ray_transform"]  # as checkpoints were before cameras had one
    torch.save(saved, tmp_path / "older.ckpt")
    older = PanopticFieldModule.load_from_checkpoint(tmp_path / "older.ckpt", map_location="cpu")
    assert torch.equal(older.ray_transform, torch.eye(3))


def test_a_seeded_training_is_the_same_to_the_bit_and_another_seed_is_not(small_scene_dir, cache_root, tmp_path):
    # past the warm-up, so that the occupancy grid, its sampler and the compiled grid's threads all take part
    common = ["trainer.max_steps=15", "callbacks.panel.every_n_steps=100"]
    states = {}
    for name, seed in (("first", 0), ("again", 0), ("other", 1)):
        train(training_config(small_scene_dir, cache_root, tmp_path / name, [*common, f"seed={seed}"]))
        states[name] = torch.load(tmp_path / name / "checkpoints" / "last.ckpt", weights_only=False)["state_dict"]
    assert states["first"].keys() == states["again"].keys()
    for key, value in states["first"].items():
        assert torch.equal(value, states["again"][key]), key
    assert not torch.equal(states["first"]["field.hhe_1.grid.table"], states["other"]["field.hhe_1.grid.table"])


def test_training_computes_the_teacher_entries_it_lacks_unless_told_not_to(small_scene_dir, tmp_path):
    fresh = tmp_path / "cache"  # no pvlff-precompute ran here
    refused = ["teacher_caches.compute_missing=false", "trainer.max_steps=2"]
    with pytest.raises(CacheError, match="no vl cache for teacher 'described_lseg'"):
        train(training_config(small_scene_dir, fresh, tmp_path / "refused", refused))
    assert not fresh.exists() or not any(fresh.rglob("meta.json"))
    steps = ["trainer.max_steps=2", "teacher_caches.progress=false"]
    assert train(training_config(small_scene_dir, fresh, tmp_path / "run", steps))["steps"] == 2
    entries = sorted(p.name.split("-")[0] for p in (fresh / "room-s0").iterdir() if (p / "meta.json").is_file())
    assert entries == ["described_lseg", "image_sam"]


@pytest.mark.parametrize("views", ["test", "train"])
def test_evaluate_after_takes_the_held_out_scores_from_the_evaluations_renders(
    views, small_scene_dir, cache_root, tmp_path, monkeypatch
):
    import pvlff.training.fit as stage

    rendered = {"psnr": 31.25, "depth_l1": 0.0125, "views": 4}  # as pvlff-eval's renders score
    monkeypatch.setattr(
        stage, "evaluate_run", lambda run, cfg: {"settings": {"views": views}, "reconstruction": rendered}
    )
    calls = []
    monkeypatch.setattr(stage, "held_out_scores", lambda *args: calls.append(args) or {**rendered, "psnr": 12.5})
    cfg = training_config(small_scene_dir, cache_root, tmp_path, [*TINY, "trainer.max_steps=3", "evaluate_after=true"])
    scores = train(cfg)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    # of the test views, the evaluation's renders are the held-out ones: no second pass over them
    assert saved["psnr"] == (31.25 if views == "test" else 12.5) and len(calls) == (views == "train")
    assert saved["steps"] == 3 and scores["eval"]["reconstruction"] == rendered


def test_evaluate_afters_settings_are_composed_before_training_so_a_wrong_one_costs_no_steps(
    small_scene_dir, cache_root, tmp_path
):
    from hydra.errors import ConfigCompositionException

    extra = ["trainer.max_steps=3", "evaluate_after=true", "eval_overrides=['no_such_setting=1']"]
    with pytest.raises(ConfigCompositionException, match="no_such_setting"):
        train(training_config(small_scene_dir, cache_root, tmp_path, extra))
    assert not (tmp_path / "checkpoints").exists()


def test_views_take_the_colour_of_the_samples_that_weigh_and_training_of_every_sample(run):
    from pvlff.inference.trained_run import load_field

    _, scene, module, _ = load_field(run, "last.ckpt")
    uv = torch.rand(200, 2, generator=torch.Generator().manual_seed(0)) * torch.tensor(scene.image_size[::-1])
    rays = module.rays_of({"frame": torch.zeros(200, dtype=torch.long), "uv": uv})

    def render(floor, grad=False):
        module.sampling = dataclasses.replace(module.sampling, render_colour_min_weight=floor)
        with torch.set_grad_enabled(grad):
            return {k: v.detach() for k, v in module.render_rays(*rays).items()}

    every, floored, coarse = render(None), render(1e-4), render(0.2)
    samples = int(every["samples_per_ray"])
    assert (every["rgb"] - floored["rgb"]).abs().max() <= samples * 1e-4  # what the skipped samples could add
    assert not torch.equal(every["rgb"], coarse["rgb"])  # the floor is applied
    for key in ("depth", "semantic", "instance"):
        assert torch.equal(every[key], floored[key]), key
    assert torch.equal(render(0.2, grad=True)["rgb"], render(None, grad=True)["rgb"])  # training: every sample


def test_the_held_out_scores_take_at_most_heldout_views_test_views(small_scene_dir, cache_root, small_scene, tmp_path):
    assert len(small_scene.split["test"]) > 1
    for most, run in (("1", "one"), ("null", "all")):
        overrides = ["trainer.max_steps=2", f"heldout_views={most}"]
        train(training_config(small_scene_dir, cache_root, tmp_path / run, overrides))
    saved = {run: json.loads((tmp_path / run / "metrics.json").read_text()) for run in ("one", "all")}
    assert saved["one"]["views"] == 1 and saved["all"]["views"] == len(small_scene.split["test"])
