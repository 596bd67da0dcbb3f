"""Writing a built-in procedural scene and its contact sheet."""

from __future__ import annotations

import logging
import time
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from data_modules.atomic import atomic_file
from data_modules.classes import ClassSet
from data_modules.procedural.generator import generate_scene
from data_modules.readers.builtin import MANIFEST, read_manifest, read_scene, write_scene
from data_modules.readers.nerfstudio import write_nerfstudio
from pvlff.viz.contact_sheet import write_contact_sheet

log = logging.getLogger(__name__)


def generate(cfg: DictConfig) -> Path:
    """Generate the scene of `cfg` into `cfg.scene_dir`, unless it is already there with the
    same settings, and write it in nerfstudio's format too where `nerfstudio_dir` is set;
    returns the scene folder."""
    target = make_scene(cfg)
    if cfg.nerfstudio_dir:
        log.info("wrote %s", write_nerfstudio(read_scene(target), Path(cfg.nerfstudio_dir)))
    return target


def make_scene(cfg: DictConfig) -> Path:
    classes = ClassSet.from_config(cfg.classes)
    target = Path(cfg.scene_dir)
    settings = {"seed": int(cfg.seed), "scene": OmegaConf.to_container(cfg.scene, resolve=True)}
    # a room seen by the exact sensor keeps the settings it was generated with before sensors existed
    if any(cfg.sensor[k] is not None for k in ("depth", "pose", "exposure")):
        settings["sensor"] = OmegaConf.to_container(cfg.sensor, resolve=True)
    if (target / MANIFEST).is_file():
        same = read_manifest(target).get("settings") == settings
        if same and not cfg.overwrite:
            log.info("scene %s is up to date", target)
            return target
        if not same and not cfg.overwrite:
            raise FileExistsError(
                f"{target}: holds a scene generated with other settings; "
                "pass overwrite=true to replace it, or choose another scene_dir"
            )
    elif target.exists() and any(target.iterdir()):
        raise FileExistsError(f"{target}: exists and is not a built-in scene folder (no {MANIFEST}); not touching it")

    start = time.perf_counter()
    scene = generate_scene(cfg.scene, classes, int(cfg.seed), cfg.progress, cfg.sensor)
    write_scene(scene, target, settings)
    with atomic_file(target / "contact_sheet.png") as tmp:
        write_contact_sheet(scene, cfg.contact_sheet_views, tmp)
    things = {classes.names[c]: 0 for c in classes.thing_ids}
    for class_id in scene.metadata["instance_classes"].values():
        if classes.thing[class_id]:
            things[classes.names[class_id]] += 1
    log.info(
        "wrote %s: %d views (%d test) at %dx%d, %d labelled points, things %s, in %.1f s",
        target,
        scene.num_frames,
        len(scene.split["test"]),
        scene.image_size[1],
        scene.image_size[0],
        len(scene.points.xyz),
        {k: v for k, v in things.items() if v},
        time.perf_counter() - start,
    )
    log.info("contact sheet: %s", target / "contact_sheet.png")
    return target
