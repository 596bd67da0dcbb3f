"""pvlff as a user installs it: a wheel in a fresh virtual environment, run from an empty folder."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

from conftest import SMALL_SCENE, TINY

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


def run(args: list, cwd: Path, env: dict) -> subprocess.CompletedProcess:
    result = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, f"{args}\n{result.stdout[-2000:]}\n{result.stderr[-4000:]}"
    return result


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    """A venv holding only the pvlff wheel; its dependencies are the running environment's
    (added as a path, so no editable install of pvlff is activated there)."""
    tmp = tmp_path_factory.mktemp("wheel")
    # built from a copy of the tracked files: a build/ folder left in the checkout could carry stale modules
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    source = tmp / "source"
    for name in tracked:
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, source / name)
    run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", tmp / "dist", source],
        tmp,
        {**os.environ},
    )
    (wheel,) = (tmp / "dist").glob("pvlff-*.whl")
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    site = Path(run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], tmp, {}).stdout.strip())
    (site / "running_environment.pth").write_text(sysconfig.get_path("purelib") + "\n")
    run(
        [sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index", wheel],
        tmp,
        {**os.environ},
    )
    return wheel, env_dir


def test_the_wheel_holds_every_module_and_config(wheel_env):
    wheel, _ = wheel_env
    names = set(zipfile.ZipFile(wheel).namelist())
    sources = {
        str(p.relative_to(ROOT / "src")) for ext in ("py", "cpp") for p in (ROOT / "src" / "pvlff").rglob(f"*.{ext}")
    }
    sources |= {str(p.relative_to(ROOT)) for p in (ROOT / "data_modules").rglob("*.py")}
    configs = {f"pvlff/conf/{p.relative_to(ROOT / 'conf')}" for p in (ROOT / "conf").rglob("*") if p.is_file()}
    assert sources and configs and not (sources | configs) - names


def test_the_installed_wheel_runs_every_stage_from_an_empty_folder(wheel_env, tmp_path):
    _, env_dir = wheel_env
    work = tmp_path / "empty"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PVLFF_CONFIG_DIR", "PYTHONPATH")}
    env["PVLFF_OUTPUTS"] = str(tmp_path / "outputs")
    bin_dir = env_dir / "bin"
    where = run(
        [bin_dir / "python", "-c", "import pvlff, data_modules; print(pvlff.__file__, data_modules.__file__)"],
        work,
        env,
    )
    assert str(ROOT) not in where.stdout and str(env_dir) in where.stdout
    run([bin_dir / "pvlff-generate", *SMALL_SCENE], work, env)
    scene = tmp_path / "outputs" / "scenes" / "room-s0"
    assert (scene / "scene.json").is_file()
    data = [f"data.reader.path={scene}"]
    run([bin_dir / "pvlff-precompute", *data, "progress=false"], work, env)
    run([bin_dir / "pvlff-train", *data, *TINY, "trainer.max_steps=20"], work, env)
    (train_run,) = (tmp_path / "outputs" / "train" / "runs").iterdir()
    assert json.loads((train_run / "metrics.json").read_text())["steps"] == 20
    run([bin_dir / "pvlff-eval", "panels=false", "instances.sample=2000", "instances.min_cluster_size=20"], work, env)
    (eval_run,) = (tmp_path / "outputs" / "eval" / "runs").iterdir()
    metrics = json.loads((eval_run / "metrics.json").read_text())
    assert metrics["settings"]["step"] == 20 and metrics["miou"] is not None
    table = run([bin_dir / "pvlff-table", f"multirun_dir={train_run.parent}"], work, env)
    assert train_run.name in table.stdout and "no eval/metrics.json" in table.stdout  # that run was not evaluated
    assert sorted(p.name for p in work.iterdir()) == []  # nothing written into the folder it ran from
    # PVLFF_CONFIG_DIR is honoured: an empty folder there is named in the error
    missing = subprocess.run(
        [bin_dir / "pvlff-generate"],
        cwd=work,
        env={**env, "PVLFF_CONFIG_DIR": str(work)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert missing.returncode != 0 and f"pvlff configs not found in {work}" in missing.stderr
