"""Loading real model weights from local files only, with errors that say what was expected."""

from __future__ import annotations

import importlib
from pathlib import Path

import torch
from torch import nn


def require(module: str, extra: str):
    """Import an optional dependency, or say which pvlff extra brings it."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"{module} is needed for this teacher: pip install 'pvlff[{extra}]' ({e})") from e


def read_state_dict(path: str | None, what: str, expected: str) -> dict[str, torch.Tensor]:
    """The tensors of a local checkpoint (a state dict, a wrapped one, or a TorchScript archive)."""
    if path is None or not Path(path).is_file():
        raise FileNotFoundError(
            f"{what}: checkpoint {path!r} not found; expected a local file ({expected}). "
            "pvlff never downloads weights: fetch the file yourself and set its path in the teacher config"
        )
    try:
        loaded = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as plain_error:  # noqa: BLE001 - TorchScript archives (OpenAI CLIP) need jit.load
        try:
            loaded = torch.jit.load(path, map_location="cpu").state_dict()
        except Exception:  # noqa: BLE001
            raise ValueError(f"{path}: not a PyTorch checkpoint for {what} ({plain_error})") from None
    for key in ("state_dict", "model", "teacher"):  # common wrappers
        if isinstance(loaded, dict) and key in loaded and isinstance(loaded[key], dict):
            loaded = loaded[key]
    if not isinstance(loaded, dict) or not all(isinstance(v, torch.Tensor) for v in loaded.values()):
        raise ValueError(f"{path}: expected a state dict of tensors for {what}")
    return dict(loaded)


def load_weights(module: nn.Module, state: dict[str, torch.Tensor], path: str, what: str) -> None:
    """Load `state` into `module` exactly: every key present, every shape right."""
    own = module.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    wrong = sorted(k for k in set(own) & set(state) if own[k].shape != state[k].shape)
    if missing or unexpected or wrong:
        details = [
            f"{len(missing)} missing (e.g. {missing[:3]})" if missing else "",
            f"{len(unexpected)} unexpected (e.g. {unexpected[:3]})" if unexpected else "",
            f"{len(wrong)} of another shape (e.g. {wrong[0]}: {tuple(state[wrong[0]].shape)} "
            f"vs {tuple(own[wrong[0]].shape)})"
            if wrong
            else "",
        ]
        raise ValueError(f"{path}: not a checkpoint of {what}: keys " + "; ".join(d for d in details if d))
    module.load_state_dict(state)
