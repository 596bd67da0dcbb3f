"""The paper's ablation grid as a Hydra multirun of pvlff-train (train, then evaluate, each job),
through the launchers users run, then pvlff-table; a failed job and the dashboards."""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import TINY, assert_same_weights, compose_config, training_config
from data_modules.atomic import atomic_file
from pvlff.config import train_dir_of
from pvlff.runs import (
    RESUMED_SWEEP,
    RUN_ID_FILE,
    SWEPT_KEYS,
    claim_folder,
    in_place_args,
    last_checkpoint,
    run_folder,
)
from pvlff.training.fit import train

ROWS = sorted(p.stem for p in (Path(__file__).parents[1] / "conf" / "ablation").glob("*.yaml"))
# Table III's switches per row: feature HHE, decoupling, instance feature, slow center, teacher
TABLE_III = {
    "1_semantic_on_reconstruction": ("", "", "", "", "described_lseg"),
    "2_instance_feature": ("", "", "✓", "✓", "described_lseg"),
    "3_feature_hhe": ("✓", "", "✓", "✓", "described_lseg"),
    "4_no_semantic_teacher": ("✓", "", "✓", "✓", "none"),
    "5_dino_teacher": ("✓", "", "✓", "✓", "random_conv"),
    "6_no_slow_center": ("✓", "✓", "✓", "", "described_lseg"),
    "7_full": ("✓", "✓", "✓", "✓", "described_lseg"),
}


def console(script: str, args: list[str], outputs: Path) -> subprocess.CompletedProcess:
    cli = Path(sys.executable).parent / script
    env = {**os.environ, "PVLFF_OUTPUTS": str(outputs)}
    result = subprocess.run([str(cli), *args], env=env, capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stderr[-4000:]
    return result


def sweep(small_scene_dir, cache_root, outputs: Path, extra: list[str]) -> Path:
    """A pvlff-train multirun of small jobs that evaluate themselves; returns its folder."""
    args = ["-m", f"data.reader.path={small_scene_dir}", f"cache_root={cache_root}", *TINY, "trainer.max_steps=6"]
    args += ["evaluate_after=true", "eval_overrides=['panels=false','points=false']", *extra]
    console("pvlff-train", args, outputs)
    (multirun,) = (outputs / "train" / "multiruns").iterdir()
    return multirun


def table_of(multirun: Path, outputs: Path) -> list[list[str]]:
    console("pvlff-table", [f"multirun_dir={multirun}"], outputs)
    (run,) = (outputs / "table" / "runs").iterdir()
    lines = (run / "table.md").read_text().strip().split("\n\n")[0].splitlines()[2:]  # the grid, not what follows it
    return [[c.strip() for c in line.strip("|").split("|")] for line in lines]


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["submitit_local", "joblib"])
def test_the_seven_row_grid_runs_through_a_launcher_into_the_table(launcher, small_scene_dir, cache_root, tmp_path):
    multirun = sweep(small_scene_dir, cache_root, tmp_path, [f"hydra/launcher={launcher}", "ablation=glob(*)"])
    jobs = sorted(p for p in multirun.iterdir() if p.name.isdigit())
    assert len(jobs) == 7 and not any((j / "FAILED.txt").exists() for j in jobs)
    rows = table_of(multirun, tmp_path)
    assert [r[0] for r in rows] == [f"ablation={row}" for row in ROWS]
    for row, cells in zip(ROWS, rows, strict=True):
        assert tuple(cells[1:6]) == TABLE_III[row], row
        metrics = json.loads((multirun / str(ROWS.index(row)) / "eval" / "metrics.json").read_text())
        assert (metrics["miou"] is None) == (TABLE_III[row][4] != "described_lseg")
        assert (metrics["mcov"] is None) == (TABLE_III[row][2] == "")
        assert cells[-1] == ""  # no failure
    # under the grid, each comparison the paper draws from Table III, judged on this grid's one seed
    (run,) = (tmp_path / "table" / "runs").iterdir()
    comparisons = (run / "table.md").read_text().split("\n\n")[1].splitlines()[2:]
    assert len(comparisons) == 7 and all("(one seed: no spread) |" in line for line in comparisons)


@pytest.mark.slow
def test_a_failed_job_is_recorded_and_the_sweep_goes_on(small_scene_dir, cache_root, tmp_path):
    multirun = sweep(small_scene_dir, cache_root, tmp_path, ["model.semantic_rendering=bogus,deferred"])
    assert "semantic_rendering must be per_sample or deferred" in (multirun / "0" / "FAILED.txt").read_text()
    assert (multirun / "1" / "eval" / "metrics.json").is_file()
    rows = table_of(multirun, tmp_path)
    assert len(rows) == 2 and "0: ValueError: semantic_rendering must be" in rows[0][-1] and rows[1][-1] == ""


@pytest.mark.slow
def test_a_killed_sweep_started_again_skips_finished_jobs_and_resumes_the_rest(small_scene_dir, cache_root, tmp_path):
    folder = tmp_path / "sweep"
    args = ["-m", f"data.reader.path={small_scene_dir}", f"cache_root={cache_root}", *TINY, "trainer.max_steps=60"]
    args += ["callbacks.checkpoint.every_n_train_steps=10", "callbacks.panel.every_n_steps=1000", "seed=0,1"]
    args += ["evaluate_after=true", "eval_overrides=['panels=false','points=false']", f"hydra.sweep.dir={folder}"]
    cli = Path(sys.executable).parent / "pvlff-train"
    env = {**os.environ, "PVLFF_OUTPUTS": str(tmp_path)}
    first = subprocess.Popen([str(cli), *args], env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.time() + 600
    while not (folder / "1" / "checkpoints" / "step-10.ckpt").is_file() and time.time() < deadline:
        assert first.poll() is None, "the sweep ended before it could be killed"
        time.sleep(0.02)
    os.killpg(first.pid, signal.SIGKILL)  # mid-way through job 1's training; job 0 has finished
    first.wait()
    assert (folder / "0" / "eval" / "metrics.json").is_file() and not (folder / "1" / "metrics.json").exists()
    stamp = (folder / "0" / "eval" / "metrics.json").stat().st_mtime_ns
    again = console("pvlff-train", args, tmp_path)
    log = again.stdout + again.stderr
    assert f"{folder / '0'}: this run finished here already; skipped" in log
    assert f"{folder / '1'}: resuming the interrupted run from {folder / '1' / 'checkpoints'}/" in log
    assert (folder / "0" / "eval" / "metrics.json").stat().st_mtime_ns == stamp  # not trained or scored again
    assert json.loads((folder / "1" / "metrics.json").read_text())["steps"] == 60
    assert (folder / "1" / "eval" / "metrics.json").is_file()
    rows = table_of(folder, tmp_path)
    assert len(rows) == 1 and rows[0][-1] == ""  # both seeds of one row, no failure


def submitit_task(folder: Path) -> int:
    """The pid of the process that runs a submitit job whose files are under `folder`."""
    for proc in Path("/proc").iterdir():
        try:
            argv = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:  # gone, or not a process
            continue
        if b"submitit.core._submit" in argv and any(str(folder).encode() in a for a in argv):
            return int(proc.name)
    raise AssertionError(f"no submitit task under {folder}")


@pytest.mark.slow
def test_a_submitit_job_on_its_preemption_signal_saves_requeues_and_resumes(small_scene_dir, cache_root, tmp_path):
    folder = tmp_path / "sweep"
    args = ["-m", "hydra/launcher=submitit_local", f"data.reader.path={small_scene_dir}", f"cache_root={cache_root}"]
    args += [*TINY, "trainer.max_steps=60", "callbacks.checkpoint.every_n_train_steps=10"]
    args += ["callbacks.checkpoint.every_minutes=null", "callbacks.panel.every_n_steps=1000"]
    args.append(f"hydra.sweep.dir={folder}")
    cli = Path(sys.executable).parent / "pvlff-train"
    env = {**os.environ, "PVLFF_OUTPUTS": str(tmp_path)}
    sweep = subprocess.Popen([str(cli), *args], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 600
    while not (folder / "0" / "checkpoints" / "step-10.ckpt").is_file() and time.time() < deadline:
        assert sweep.poll() is None, "the job ended before its preemption"
        time.sleep(0.02)
    os.kill(submitit_task(folder / ".submitit"), signal.SIGUSR2)  # what SLURM sends before the time limit
    out, _ = sweep.communicate(timeout=1200)
    assert sweep.returncode == 0, out[-4000:]
    log = (folder / "0" / "train.log").read_text()
    saved = re.search(r"saved (\S+last\.ckpt) at step (\d+); submitit requeues the job", log)
    assert saved is not None and int(saved.group(2)) >= 10, log[-4000:]
    assert f"resuming the interrupted run from {saved.group(1)}" in log
    (job_log,) = (folder / ".submitit").glob("*/*_0_log.out")
    assert "Requeued job" in job_log.read_text() + next(job_log.parent.glob("*_0_log.err")).read_text()
    assert json.loads((folder / "0" / "metrics.json").read_text())["steps"] == 60


@pytest.mark.slow
def test_a_killed_run_resumed_in_place_ends_as_a_straight_run_with_its_logs_continued(
    small_scene_dir, cache_root, tmp_path, monkeypatch
):
    args = [f"data.reader.path={small_scene_dir}", f"cache_root={cache_root}", *TINY, "trainer.max_steps=40"]
    args += ["callbacks.checkpoint.every_n_train_steps=10", "callbacks.checkpoint.every_minutes=null"]
    args += ["callbacks.panel.every_n_steps=1000", "trainer.log_every_n_steps=5", "logger=[csv,tensorboard,wandb]"]
    cli = Path(sys.executable).parent / "pvlff-train"
    # both parts started as from a Python process with a wandb service of its own (here one that is
    # gone): a run must not join it, or the killed part's id stays held there
    monkeypatch.setenv("WANDB_SERVICE", f"3-{os.getpid()}-unix-{tmp_path / 'gone' / 'socket'}")
    env = {**os.environ, "PVLFF_OUTPUTS": str(tmp_path / "killed")}
    first = subprocess.Popen([str(cli), *args], env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)  # fmt: skip
    runs, deadline = tmp_path / "killed" / "train" / "runs", time.time() + 600
    while not list(runs.glob("*/checkpoints/step-20.ckpt")) and time.time() < deadline:
        assert first.poll() is None, "the run ended before it could be killed"
        time.sleep(0.02)
    # kill -9 of the job between the checkpoints of steps 20 and 30, as a cluster kills one: its
    # processes together (wandb's service, left alive, would hold the run's id for a while)
    os.killpg(first.pid, signal.SIGKILL)
    first.wait()
    (folder,) = runs.iterdir()
    assert not (folder / "metrics.json").exists()
    started = (folder / ".hydra" / "overrides.yaml").read_text()
    log = console("pvlff-train", ["resume=latest"], tmp_path / "killed")
    assert f"{folder}: resuming the interrupted run from {folder / 'checkpoints'}/" in log.stdout + log.stderr
    assert list(runs.iterdir()) == [folder]  # in its own folder, not a new one
    assert (folder / ".hydra" / "overrides.yaml").read_text() == started  # the record of what the run is
    assert json.loads((folder / "metrics.json").read_text())["steps"] == 40
    console("pvlff-train", args, tmp_path / "straight")
    (straight,) = (tmp_path / "straight" / "train" / "runs").iterdir()
    assert_same_weights(folder / "checkpoints" / "last.ckpt", straight / "checkpoints" / "last.ckpt")
    # the logs go on: each step's loss once, in order, over both parts
    with open(folder / "csv" / "metrics.csv", newline="") as file:
        steps = [int(r["step"]) for r in csv.DictReader(file) if r["train/loss_rgb"]]
    assert steps == sorted(set(steps)) and steps[0] < 20 < steps[-1]
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(folder / "tensorboard"))
    events.Reload()
    steps = [e.step for e in events.Scalars("train/loss_rgb")]
    assert steps == sorted(set(steps)) and steps[0] < 20 < steps[-1]
    run_id = (folder / "run_id").read_text()
    parts = sorted((folder / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(parts) == 2 and all(p.name == f"run-{run_id}.wandb" for p in parts)  # one wandb run, resumed


def test_resume_of_a_folder_becomes_that_runs_own_command_there(tmp_path, monkeypatch):
    for name in (RESUMED_SWEEP, SWEPT_KEYS):  # set here, so that what in_place_args sets is undone after
        monkeypatch.setenv(name, "")
        monkeypatch.delenv(name)
    assert in_place_args(["resume=false", "seed=3"], train_dir_of) == ["resume=false", "seed=3"]
    job = tmp_path / "sweep" / "4"
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text("- ablation=5_dino_teacher\n- seed=2\n")
    with pytest.raises(FileNotFoundError, match=rf"resume={job}: {job} is not a pvlff-train run folder"):
        in_place_args([f"resume={job}"], train_dir_of)
    (job / "run_settings.json").write_text("{}")
    with pytest.raises(ValueError, match="continues one run: drop -m"):
        in_place_args(["-m", f"resume={job}"], train_dir_of)
    (job.parent / "multirun.yaml").write_text("hydra:\n  overrides:\n    task: [ablation=glob(*), seed=2]\n")
    args = in_place_args([f"resume={job}", "logger=[csv,wandb]"], train_dir_of)
    assert args[:3] == ["ablation=5_dino_teacher", "seed=2", "logger=[csv,wandb]"]
    assert args[3:] == [f"hydra.run.dir={job}", "hydra.output_subdir=null", "resume=true"]
    assert os.environ[RESUMED_SWEEP] == str(job.parent) and os.environ[SWEPT_KEYS] == "ablation"
    with pytest.raises(FileNotFoundError, match=rf"latest: no pvlff-train run under {tmp_path / 'empty' / 'train'}"):
        in_place_args(["resume=latest", f"paths.output_root={tmp_path / 'empty'}"], train_dir_of)


def test_every_commands_latest_is_the_run_whose_training_started_last(tmp_path):
    def run_folder_at(folder: Path, start_s: int) -> Path:
        claim_folder(folder, {"seed": start_s}, replace=True)
        (folder / ".hydra").mkdir()
        (folder / ".hydra" / "config.yaml").write_text("{}")
        (folder / ".hydra" / "overrides.yaml").write_text(f"- seed={start_s}\n")
        os.utime(folder / RUN_ID_FILE, (start_s, start_s))
        return folder

    train = tmp_path / "train"
    single = run_folder_at(train / "runs" / "2026-12-18_10-00-00", 100)
    run_folder_at(train / "multiruns" / "2026-12-18_09-00-00" / "0", 200)
    job = run_folder_at(train / "multiruns" / "2026-12-18_09-00-00" / "1", 300)  # a later start, an earlier name
    run_folder_at(train / "runs" / "2026-12-18_11-00-00" / "not_a_run", 400).joinpath(RUN_ID_FILE).unlink()
    claim_folder(single, {"seed": 100}, replace=False)  # resumed: it keeps its start

    def latest_of(command: str) -> Path:
        if command == "train":
            args = in_place_args(["resume=latest", f"paths.output_root={tmp_path}"], train_dir_of)
            return Path(next(a for a in args if a.startswith("hydra.run.dir=")).split("=", 1)[1])
        cfg = compose_config(command, [f"paths.output_root={tmp_path}"])
        return run_folder(cfg.run_dir, Path(cfg.train_dir))

    assert {command: latest_of(command) for command in ("train", "eval", "query", "view")} == dict.fromkeys(
        ("train", "eval", "query", "view"), job.resolve()
    )


def test_an_interrupted_run_resumes_from_its_last_whole_checkpoint_not_a_write_a_kill_cut_short(tmp_path):
    folder = tmp_path / "checkpoints"
    for second, name in enumerate(("step-10.ckpt", "last.ckpt")):
        with atomic_file(folder / name) as tmp:
            tmp.write_bytes(b"whole")
            os.utime(tmp, (second, second))
    with atomic_file(folder / "step-20.ckpt") as tmp:  # a kill here leaves this newer file behind
        tmp.write_bytes(b"cut sh")
        os.utime(tmp, (2, 2))
        assert tmp.suffix == ".ckpt" and last_checkpoint(folder) == folder / "last.ckpt"
    assert last_checkpoint(folder) == folder / "step-20.ckpt"
    assert last_checkpoint(tmp_path / "none") is None


def test_a_run_folder_holding_a_run_of_other_settings_is_refused(small_scene_dir, cache_root, tmp_path):
    train(training_config(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=2"]))
    with pytest.raises(ValueError, match=rf"{tmp_path}: holds a run of other settings \(differing: \['max_steps'\]\)"):
        train(training_config(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=3"]))
    assert train(training_config(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=3", "resume=false"]))
    assert json.loads((tmp_path / "run_settings.json").read_text())["max_steps"] == 3  # the folder's run now


def wandb_file_records(path: Path) -> list:
    """The whole records written so far to an offline wandb run file (run-*.wandb: wandb's block
    log of protobuf records, read here as wandb writes it; a record cut by the end is left out)."""
    from wandb.proto import wandb_internal_pb2

    data, block, pos = path.read_bytes(), 32768, 7  # after the ':W&B' file header
    raws, pending = [], b""
    while pos + 7 <= len(data):
        left = block - pos % block
        _, length, kind = struct.unpack("<IHB", data[pos : pos + 7])
        if left < 7 or (length == 0 and kind == 0):  # the padded tail of a block
            pos += left
            continue
        if pos + 7 + length > len(data):
            break
        pending += data[pos + 7 : pos + 7 + length]
        pos += 7 + length
        if kind in (1, 4):  # a whole record, or the last piece of one
            raws.append(pending)
            pending = b""
    records = [wandb_internal_pb2.Record() for _ in raws]
    for record, raw in zip(records, raws, strict=True):
        record.ParseFromString(raw)
    return records


def wandb_records(path: Path, wait_s: float = 60.0) -> tuple[dict, set[str], dict | None]:
    """The config, the logged history keys and the run's group and name of a finished offline wandb
    run. wandb's service writes the file on its own and closes it after `finish()` has returned
    (the file holds its header alone until then), so this waits for the run's exit record."""
    deadline = time.monotonic() + wait_s
    while True:
        records = wandb_file_records(path)
        kinds = [r.WhichOneof("record_type") for r in records]
        if kinds[-1:] == ["exit"]:
            break
        if time.monotonic() > deadline:
            pytest.fail(f"{path}: no exit record {wait_s} s after the run finished; records: {kinds}")
        time.sleep(0.2)
    config, history, run = {}, set(), None
    for record, kind in zip(records, kinds, strict=True):
        # the config comes in config records, and may come inside the run record when wandb starts
        # the run with it already set
        items = record.config.update if kind == "config" else record.run.config.update if kind == "run" else []
        config.update({item.key: json.loads(item.value_json) for item in items})
        if kind == "history":
            history.update(item.key or "/".join(item.nested_key) for item in record.history.item)
        if kind == "run":
            run = {"group": record.run.run_group, "name": record.run.display_name}
    return config, history, run


def test_an_offline_wandb_run_has_the_metrics_and_the_config(small_scene_dir, cache_root, tmp_path):
    extra = ["trainer.max_steps=6", "logger=[csv,wandb]", f"logger.wandb.save_dir={tmp_path}"]
    train(training_config(small_scene_dir, cache_root, tmp_path, extra))
    (run,) = (tmp_path / "wandb").glob("offline-run-*/run-*.wandb")
    config, history, _ = wandb_records(run)
    assert config["model"]["feature_hhe"] is True and config["max_steps"] == 6 and config["seed"] == 0
    assert config["teacher"]["vl"]["name"] == "described_lseg"
    assert {"train/loss_rgb", "train/loss_contrastive", "train/psnr", "val/psnr", "heldout/psnr"} <= history


@pytest.mark.slow
def test_a_grids_dashboard_runs_are_grouped_by_sweep_and_named_by_row_and_seed(small_scene_dir, cache_root, tmp_path):
    args = ["-m", f"data.reader.path={small_scene_dir}", f"cache_root={cache_root}", *TINY, "trainer.max_steps=4"]
    args += [
        "trainer.log_every_n_steps=1",
        "logger=[csv,tensorboard,wandb]",
        "ablation=6_no_slow_center,7_full",
        "seed=1",
    ]
    console("pvlff-train", args, tmp_path)
    (multirun,) = (tmp_path / "train" / "multiruns").iterdir()
    for job, row in ((multirun / "0", "ablation=6_no_slow_center"), (multirun / "1", "ablation=7_full")):
        (wandb_file,) = (job / "wandb").glob("offline-run-*/run-*.wandb")
        config, history, run = wandb_records(wandb_file)
        assert run["group"] == multirun.name  # one group a sweep: its runs side by side
        assert row in run["name"].split(",") and "seed=1" in run["name"].split(",")
        assert config["seed"] == 1 and {"train/loss_rgb", "heldout/psnr"} <= history
        # TensorBoard on the multirun folder names each run <job>/tensorboard/<its overrides>
        events = list((job / "tensorboard").rglob("events.out.tfevents.*"))
        assert events and all(row in e.parent.name and "seed=1" in e.parent.name for e in events)
