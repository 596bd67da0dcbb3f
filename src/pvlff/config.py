"""Where the Hydra configs live, their resolvers, and building objects from them."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from pvlff import runs


def config_dir() -> Path:
    """PVLFF_CONFIG_DIR if set; else the configs shipped as `pvlff.conf` (inside an installed
    wheel, or the checkout's conf/ through an editable install); else the checkout's conf/ (the
    source tree on PYTHONPATH)."""
    if "PVLFF_CONFIG_DIR" in os.environ:
        path = Path(os.environ["PVLFF_CONFIG_DIR"])
    else:
        spec = importlib.util.find_spec("pvlff.conf")
        shipped = list(spec.submodule_search_locations) if spec and spec.submodule_search_locations else []
        path = Path(shipped[0]) if shipped else Path(__file__).resolve().parents[2] / "conf"
    if not (path / "generate.yaml").is_file():
        raise FileNotFoundError(
            f"pvlff configs not found in {path}: reinstall pvlff (its wheel ships them) or set "
            "PVLFF_CONFIG_DIR to a folder holding pvlff's conf/"
        )
    return path


# ${pvlff.conf_dir:} in configs: where data files shipped in conf/ (class maps) are read from
OmegaConf.register_new_resolver("pvlff.conf_dir", lambda: str(config_dir()), replace=True)
# dashboards: a sweep's runs share a group (the sweep folder's name) and are named by what it
# varies; a run keeps its folder's id (pvlff.runs)
OmegaConf.register_new_resolver("pvlff.sweep_name", runs.sweep_name, replace=True)
OmegaConf.register_new_resolver("pvlff.job_name", runs.job_name, replace=True)
OmegaConf.register_new_resolver("pvlff.run_id", runs.run_id, replace=True)


def instantiate_group(cfg: DictConfig | None) -> list:
    """The objects of a mapping group (name -> config with `_target_`), e.g. loggers or callbacks."""
    if not cfg:
        return []
    return [instantiate(c) for c in cfg.values() if c is not None and "_target_" in c]


# settings renamed: an override of the old name is refused with the new one
RENAMED = {
    "denoise_scope": "denoise.scope",
    "denoise_min_share": "denoise.min_share",
    "denoise_stuff_margin": "denoise.stuff_margin",
    "denoise_stuff_margin_unit": "denoise.stuff_margin_unit",
    "instances.level": "instance_level",
    "eval_chunk": "chunk",
    "train_runs": "train_dir",
}


def check_renamed(overrides: list[str]) -> None:
    """Refuse command-line overrides of renamed settings, naming what they are called now."""
    for override in overrides:
        key, _, value = override.lstrip("+~").partition("=")
        if key in RENAMED:
            raise ValueError(f"{key} is now {RENAMED[key]}: write {RENAMED[key]}={value}")
        if key == "denoise" and value and not value.startswith("{"):
            raise ValueError(f"denoise is now a group of settings: write denoise.method={value}")


def compose_stage(name: str, overrides: list[str]) -> DictConfig:
    """The root config `name` with overrides, from inside a running Hydra app or outside one."""
    check_renamed(overrides)
    if GlobalHydra.instance().is_initialized():
        return compose(config_name=name, overrides=overrides)
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        return compose(config_name=name, overrides=overrides)


def train_dir_of(overrides: list[str]) -> Path:
    """Where pvlff-train with `overrides` puts its runs (runs/ and multiruns/)."""
    cfg = compose_stage("train", [o for o in overrides if not o.startswith("hydra.")])
    return Path(cfg.paths.output_root) / "train"
