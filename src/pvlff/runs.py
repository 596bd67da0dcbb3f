"""Run folders: what one is, which one started last, resuming one, a sweep's names, a run's id.

A run folder is `<output_root>/train/runs/<time>/` (a single run) or
`<output_root>/train/multiruns/<time>/<job>/` (a sweep's job), holding
```
  run_settings.json   what the run is of (written when it starts; another run is refused there)
  run_id              its id on the dashboards, written when it starts and kept when it resumes
                      there: its modification time is the run's start
  .hydra/             the config and overrides it started with
  checkpoints/, metrics.json (held-out scores, when it finished), eval/ (with evaluate_after)
```
"latest" means the same for every command: the run folder, single run or sweep job, whose
training started last. Running a folder again skips a run that finished there and resumes an
interrupted one from its last checkpoint; a killed sweep started again into its folder does only
what is left, and `pvlff-train resume=<run folder>|latest` does it for one run, in its own folder.
"""

from __future__ import annotations

import json
import logging
import os
import secrets
from collections.abc import Callable
from pathlib import Path

import torch
import yaml
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from data_modules.atomic import atomic_file, is_partial

log = logging.getLogger(__name__)

SETTINGS_FILE = "run_settings.json"
RUN_ID_FILE = "run_id"
CONFIG_FILE = Path(".hydra") / "config.yaml"
SWEPT_KEYS = "PVLFF_SWEPT_KEYS"  # the keys a multirun sweeps, set by its command for every job (any launcher)
RESUMED_SWEEP = "PVLFF_RESUMED_SWEEP"  # the sweep folder of a sweep job resumed in place (resume=<job>)


def is_run_folder(folder: Path) -> bool:
    return (folder / SETTINGS_FILE).is_file() and (folder / RUN_ID_FILE).is_file() and (folder / CONFIG_FILE).is_file()


def started(folder: Path) -> int:
    """When the run of `folder` started (ns since the epoch)."""
    return (folder / RUN_ID_FILE).stat().st_mtime_ns


def latest_run(train_dir: Path) -> Path:
    """The run folder under `train_dir` (single run or sweep job) whose training started last."""
    found = [p for p in (*train_dir.glob("runs/*"), *train_dir.glob("multiruns/*/*")) if is_run_folder(p)]
    if not found:
        raise FileNotFoundError(f"latest: no pvlff-train run under {train_dir} (runs/* or multiruns/*/*)")
    return max(found, key=started).resolve()


def run_folder(run_dir: str, train_dir: Path) -> Path:
    """The run folder `run_dir` names: a folder, one of its checkpoints (.ckpt), or latest."""
    if run_dir == "latest":
        return latest_run(train_dir)
    path = Path(run_dir).resolve().parents[1] if run_dir.endswith(".ckpt") else Path(run_dir)
    if not (path / CONFIG_FILE).is_file():
        raise FileNotFoundError(f"{path}: not a pvlff-train run folder (no {CONFIG_FILE})")
    return path


def claim_folder(root: Path, settings: dict, replace: bool) -> None:
    """Record `settings` as the run of `root`: in place of what it held with `replace` (a new
    run, a new id and start), else refusing a folder that holds a run of other settings."""
    path = root / SETTINGS_FILE
    if path.is_file() and not replace:
        saved = json.loads(path.read_text())
        if saved != settings:
            differing = sorted(k for k in saved.keys() | settings.keys() if saved.get(k) != settings.get(k))
            raise ValueError(
                f"{root}: holds a run of other settings (differing: {differing}); run it elsewhere or delete the folder"
            )
        return
    root.mkdir(parents=True, exist_ok=True)
    with atomic_file(root / RUN_ID_FILE) as tmp:
        tmp.write_text(secrets.token_hex(4))
    with atomic_file(path) as tmp:
        tmp.write_text(json.dumps(settings, indent=1, sort_keys=True))


def finished_scores(root: Path, evaluated: bool) -> dict | None:
    """The scores of a run that finished in `root` (its held-out scores, and its evaluation where
    `evaluated`), None where it did not."""
    files = {"heldout": root / "metrics.json", "eval": root / "eval" / "metrics.json"}
    if not files["heldout"].is_file() or (evaluated and not files["eval"].is_file()):
        return None
    scores = json.loads(files["heldout"].read_text())
    if evaluated:
        scores["eval"] = json.loads(files["eval"].read_text())
    return scores


def last_checkpoint(checkpoints: Path) -> Path | None:
    """The checkpoint an interrupted run resumes from: the one written last (last.ckpt, or the
    step's own file where the run was killed between the two), None where there is none. A
    checkpoint a kill cut short is not one."""
    found = [p for p in checkpoints.glob("*.ckpt") if not is_partial(p)] if checkpoints.is_dir() else []
    found.sort(key=lambda p: p.stat().st_mtime_ns)
    return found[-1] if found else None


def previous_run(cfg: DictConfig, settings: dict) -> tuple[dict | None, str | None, int | None]:
    """What the run folder of a train config holds of its run of `settings` already (with
    `resume`): its scores where it finished there (else None), the checkpoint to train from
    (`ckpt_path`, or an interrupted run's) and, where the run resumes in its folder, the step it
    resumes from (the loggers continue there)."""
    root = Path(cfg.trainer.default_root_dir)
    claim_folder(root, settings, replace=not cfg.resume)
    if not cfg.resume:
        return None, cfg.ckpt_path, None
    done = finished_scores(root, cfg.evaluate_after)
    if done is not None:
        log.info("%s: this run finished here already; skipped (resume=false trains it again)", root)
        return done, None, None
    checkpoint = cfg.callbacks.get("checkpoint")
    found = last_checkpoint(Path(checkpoint.dirpath)) if checkpoint is not None and cfg.ckpt_path is None else None
    if found is None:
        return None, cfg.ckpt_path, None
    step = int(torch.load(found, map_location="cpu", weights_only=True, mmap=True)["global_step"])
    log.info("%s: resuming the interrupted run from %s (step %d)", root, found, step)
    return None, str(found), step


def in_place_args(args: list[str], train_dir: Callable[[list[str]], Path]) -> list[str]:
    """pvlff-train's arguments, with `resume=<run folder>|latest` made into that run's own command
    in its own folder (the overrides it was started with, then `args`' others, which may change
    what does not define the run, e.g. loggers); `args` as they are for resume=true|false.
    `train_dir(overrides)`: where the runs of those overrides go (for latest)."""
    given = [a for a in args if a.startswith("resume=")]
    value = given[-1].split("=", 1)[1] if given else "true"
    if value.lower() in ("true", "false"):
        return args
    others = [a for a in args if not a.startswith("resume=")]
    if "-m" in others or "--multirun" in others:
        raise ValueError(f"resume={value} continues one run: drop -m (a sweep resumes by running it again)")
    folder = latest_run(train_dir(others)) if value == "latest" else Path(value).resolve()
    saved = folder / ".hydra" / "overrides.yaml"
    if not saved.is_file() or not (folder / SETTINGS_FILE).is_file():
        raise FileNotFoundError(
            f"resume={value}: {folder} is not a pvlff-train run folder (no {saved.name} or {SETTINGS_FILE})"
        )
    sweep = folder.parent / "multirun.yaml"
    if sweep.is_file():  # a sweep's job keeps its names on the dashboards (what the sweep varies, its group)
        task = yaml.safe_load(sweep.read_text())["hydra"]["overrides"]["task"]
        os.environ[SWEPT_KEYS] = ",".join(override_keys(task, swept_only=True))
        os.environ[RESUMED_SWEEP] = str(folder.parent)
    # .hydra/ stays as the run wrote it when it started: what defines the run, which pvlff-table reads
    return [
        *yaml.safe_load(saved.read_text()),
        *others,
        f"hydra.run.dir={folder}",
        "hydra.output_subdir=null",
        "resume=true",
    ]


def announce_sweep(args: list[str]) -> None:
    """Under -m, tell the jobs (wherever a launcher runs them) which keys the sweep varies."""
    if "-m" in args or "--multirun" in args:
        os.environ[SWEPT_KEYS] = ",".join(
            override_keys([a for a in args if "=" in a and not a.startswith("-")], swept_only=True)
        )


def override_keys(overrides: list[str], swept_only: bool) -> list[str]:
    """The keys (or config groups) of command-line overrides, or of those that sweep (a,b,
    glob(...), range(...))."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(overrides)
    return [o.key_or_group for o in parsed if o.is_sweep_override() or not swept_only]


def _sweep_job() -> tuple[Path, list[str]] | None:
    """(sweep folder, the job's overrides) of the running sweep job, or None (single runs, plain
    Python). A sweep job resumed in place runs as a single run in its folder: RESUMED_SWEEP says
    which sweep it belongs to."""
    if not HydraConfig.initialized():
        return None
    hydra_cfg = HydraConfig.get()
    if hydra_cfg.mode == RunMode.MULTIRUN:
        return Path(hydra_cfg.sweep.dir), list(hydra_cfg.overrides.task)
    if RESUMED_SWEEP in os.environ:
        return Path(os.environ[RESUMED_SWEEP]), list(hydra_cfg.overrides.task)
    return None


def sweep_name() -> str | None:
    """The running sweep's folder name (its runs' group on the dashboards), None outside a sweep."""
    return job[0].name if (job := _sweep_job()) else None


def job_name(default: str, seed: int) -> str:
    """A sweep's job on dashboards: the values it takes of what the sweep varies, and its seed
    (e.g. ablation=7_full,seed=1); `default` outside a sweep."""
    if (job := _sweep_job()) is None:
        return default
    swept = set(os.environ.get(SWEPT_KEYS, "").split(","))
    task = job[1]
    parts = [o for o, key in zip(task, override_keys(task, swept_only=False), strict=True) if key in swept]
    return ",".join(parts if any(p.startswith("seed=") for p in parts) else [*parts, f"seed={seed}"])


def run_id(folder: str) -> str | None:
    """The dashboard id of the run in `folder` (None before it started: the dashboard picks one)."""
    path = Path(folder) / RUN_ID_FILE
    return path.read_text().strip() if path.is_file() else None
