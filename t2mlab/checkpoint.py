"""Safe checkpoints: tensors and plain containers only, written atomically, config beside.

``save_checkpoint`` refuses anything that ``torch.load(weights_only=True)`` could not read
back (arbitrary pickled objects are how a checkpoint file can run code), writes to a temp
file in the same folder and renames it into place with ``os.replace`` (so an interrupted
save never leaves a half-written checkpoint), and writes the run's ``config.json`` beside it.
``load_checkpoint`` always uses ``weights_only=True`` and ``map_location="cpu"``.
"""

from __future__ import annotations

import json
import os
import pickle
import shlex
from pathlib import Path
from typing import Any

import torch

from t2mlab.config import RunConfig, from_dict, from_json, to_json
from t2mlab.errors import T2MLabError
from t2mlab.io import atomic_path

_PLAIN = (int, float, str, bool, type(None))


def _check_state(obj: Any, where: str) -> None:
    """Raise if ``obj`` holds anything but tensors, numbers, strings and plain containers."""
    if isinstance(obj, torch.Tensor) or isinstance(obj, _PLAIN):
        return
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not isinstance(k, _PLAIN):
                raise T2MLabError(f"checkpoint key {k!r} at {where} is not a plain str/int; "
                                  "use string keys.")
            _check_state(v, f"{where}.{k}")
        return
    if isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _check_state(v, f"{where}[{i}]")
        return
    raise T2MLabError(f"checkpoint entry {where} is a {type(obj).__name__}, which weights-only "
                      "loading cannot read; store tensors, numbers, strings, lists or dicts.")


def _atomic_write_bytes(path: Path, write) -> None:
    # t2mlab.io.atomic_path: temp file beside the target (mode as the umask allows, not
    # mkstemp's 0600), renamed into place only if the write succeeds
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())


def save_config(folder: str | os.PathLike, cfg: RunConfig) -> Path:
    """Write ``folder/config.json`` atomically and return its path."""
    path = Path(folder) / "config.json"
    text = to_json(cfg).encode()
    _atomic_write_bytes(path, lambda fh: fh.write(text))
    return path


OFFICIAL_SIZES_FIX = ("build the model with the official sizes of its dataset (official_config('t2m') for "
                      "HumanML3D, official_config('kit') for KIT-ML) or check the file.")


def load_state_strict(module: torch.nn.Module, state, entry: str, path, fix: str = OFFICIAL_SIZES_FIX) -> None:
    """``module.load_state_dict(state, strict=True)`` with a one-sentence error on mismatch
    (the first missing, unexpected or mis-shaped keys, then ``fix``)."""
    if not isinstance(state, dict):
        raise T2MLabError(f"entry {entry!r} of {path} is not a state dict; {fix}")
    own = module.state_dict()
    missing = [k for k in own if k not in state]
    unexpected = [k for k in state if k not in own]
    shapes = [f"{k} {tuple(state[k].shape)} vs {tuple(own[k].shape)}" for k in own
              if k in state and isinstance(state[k], torch.Tensor) and state[k].shape != own[k].shape]
    not_tensor = [k for k in own if k in state and not isinstance(state[k], torch.Tensor)]
    if missing or unexpected or shapes or not_tensor:
        parts = []
        if missing:
            parts.append(f"missing keys {missing[:4]}")
        if unexpected:
            parts.append(f"unexpected keys {unexpected[:4]}")
        if shapes:
            parts.append(f"shape mismatches {shapes[:3]} (file vs model)")
        if not_tensor:
            parts.append(f"non-tensor values at {not_tensor[:4]}")
        raise T2MLabError(f"entry {entry!r} of {path} does not fit {type(module).__name__}: {'; '.join(parts)}; {fix}")
    module.load_state_dict(state, strict=True)


def train_command(run_dir, stage: str | None = None) -> str:
    """The `train` command line that continues or repairs a run folder, as exactly as the folder
    tells: the data folder and preset from its config.json (else its provenance.json), read
    without validating them (this names the fix for a damaged folder); ``--data DIR`` where
    neither says. --set flags cannot be recovered, hence "with the same --set flags"."""
    run_dir = Path(run_dir)
    data, preset = None, None
    for name in ("config.json", "provenance.json"):
        try:
            raw = json.loads((run_dir / name).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):
            continue
        if not isinstance(raw, dict):
            continue
        section = raw.get("data")
        found = section.get("path") if isinstance(section, dict) else section
        data = data or (found if isinstance(found, str) and found else None)
        preset = preset or (raw.get("preset") if isinstance(raw.get("preset"), str) else None)
    cmd = f"python -m t2mlab train --data {shlex.quote(data) if data else 'DIR'} --out {shlex.quote(str(run_dir))}"
    if preset:
        cmd += f" --preset {preset}"
    if stage:
        cmd += f" --stage {stage}"
    return f"`{cmd}` with the same {'--set' if preset else '--preset/--set'} flags as before"


def load_config(folder: str | os.PathLike) -> RunConfig:
    """Read ``folder/config.json`` (or a path to the JSON file itself)."""
    path = Path(folder)
    if path.is_dir():
        path = path / "config.json"
    if not path.is_file():
        raise T2MLabError(f"no config.json at {path}; point at a run folder written by t2mlab.")
    def rewrite() -> str:  # only for an error: it reads the folder again
        # a damaged config.json is rewritten by the `train` command with the flags the run was trained
        # with (its stages are kept when those flags give the same stage hashes)
        return f"restore the config.json the run was trained with, or rewrite it by rerunning {train_command(path.parent)}"

    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise T2MLabError(f"{path} is not a text config (not UTF-8); {rewrite()}") from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise T2MLabError(f"{path} is not valid JSON ({exc.msg} at line {exc.lineno}); {rewrite()}") from None
    try:
        return from_dict(raw)
    except T2MLabError as err:
        raise T2MLabError(f"{path}: {err}") from None


def save_checkpoint(path: str | os.PathLike, state: dict[str, Any], cfg: RunConfig | None) -> Path:
    """Save ``state`` (tensors, state dicts, plain values) to ``path`` atomically.

    ``cfg`` (if given) is written as ``config.json`` in the same folder, so the run can be
    rebuilt from the folder alone.
    """
    path = Path(path)
    if not isinstance(state, dict):
        raise T2MLabError("a checkpoint state must be a dict of named entries.")
    _check_state(state, "state")
    _atomic_write_bytes(path, lambda fh: torch.save(state, fh))
    if cfg is not None:
        save_config(path.parent, cfg)
    return path


def load_checkpoint(path: str | os.PathLike, fix: str = "re-save or re-download it") -> dict[str, Any]:
    """Load a checkpoint with ``weights_only=True`` onto the CPU.

    A missing file, a corrupt or truncated file, or a pickle that holds arbitrary objects
    raises ``T2MLabError``; ``fix`` is the remedy its sentence ends with (a run's stage names
    the ``train --stage`` command). Torch's own message is not passed on: it suggests
    loading with ``weights_only=False``, which can run code from the file.
    """
    path = Path(path)
    if not path.is_file():
        raise T2MLabError(f"checkpoint {path} does not exist; check the run folder or train first.")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if "allowed global" in str(exc) or "Unsupported global" in str(exc):
            raise T2MLabError(f"checkpoint {path} holds objects other than tensors and plain "
                              "containers, so it is not loaded (weights_only=True); re-save its "
                              f"state dicts only, or {fix}.") from None
        raise T2MLabError(f"checkpoint {path} is corrupt or not a t2mlab/torch checkpoint "
                          f"(unreadable pickle); {fix}.") from None
    except (RuntimeError, EOFError, OSError, ValueError, AttributeError, KeyError, IndexError) as exc:
        raise T2MLabError(f"checkpoint {path} is corrupt or not a t2mlab/torch checkpoint "
                          f"({type(exc).__name__}); {fix}.") from None
    if not isinstance(state, dict):
        raise T2MLabError(f"checkpoint {path} does not hold a dict of named entries, so it was not written "
                          f"by t2mlab or the official T2M code; {fix}.")
    return state


__all__ = ["save_checkpoint", "load_checkpoint", "save_config", "load_config", "train_command"]
