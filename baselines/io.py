"""Reading datasets, writing and reading checkpoints, and `--help` from dataclass docstrings.

A checkpoint is a directory (``runs/NAME/checkpoint``, ``.../offline``, ``.../best``)::

    actor.safetensors   the actor as a weights-only submission (`navdata.eval.mlp`), with
    actor.json          its MLP config: `navdata eval --policy DIR/actor.safetensors` runs it
    config.json         the resolved run config, dataset name/version/hash, navdata version,
                        network architecture, step counters
    train_state.pt      actor, critics, targets, optimiser states, RNG states, logs (resume)
    replay.npz          the online part of the replay buffer (resume; online phase only)

It is written to ``NAME.tmp`` and then swapped in with directory renames, so a crash
leaves either the previous complete checkpoint or the new one, never a mix (if it
crashes between the two renames, the previous one is left as ``NAME.old`` and
`checkpoint_dir` finds it).
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import inspect
import json
import os
import shutil
import textwrap
from pathlib import Path
from typing import Any

import numpy as np


class TrainError(ValueError):
    """A one-line, user-facing training error (bad input, divergence, mismatch)."""


# --- datasets ----------------------------------------------------------------------------

def load_dataset(path: str | Path, state_dim: int, action_dim: int
                 ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Validate and read a navdata dataset; return (transitions, dataset info).

    Transitions: s (M, S), a (M, A), r (M,), s_next (M, S), terminated (M,) as float32.
    Info: name, version, hash (sha256 of its file manifest), episodes, frames, sim config.
    """
    from navdata.dataset import DatasetFormatError, load, validate

    root = Path(path)
    if not root.is_dir():
        raise TrainError(f"dataset {root} is not a directory")
    problems = validate(root)
    if problems:
        raise TrainError(f"dataset {root} fails validation ({len(problems)} problem"
                         f"{'s' if len(problems) > 1 else ''}): {problems[0]}")
    try:
        ds = load(root)
        raw = ds.transitions()
    except DatasetFormatError as e:
        raise TrainError(f"dataset {root}: {e}") from None
    tr = check_transitions(raw, state_dim, action_dim, str(root))
    preset = ds.meta.get("preset", {})
    manifest = json.dumps(ds.meta.get("files", {}), sort_keys=True).encode()
    info = {"path": str(root), "name": preset.get("name"), "version": preset.get("version"),
            "hash": hashlib.sha256(manifest).hexdigest(), "episodes": len(ds),
            "frames": ds.total_frames, "sim": ds.meta.get("sim")}
    return tr, info


def check_transitions(raw: dict[str, np.ndarray], state_dim: int, action_dim: int,
                      where: str) -> dict[str, np.ndarray]:
    """Check shapes against the networks; return float32 arrays."""
    s, a = np.asarray(raw["s"]), np.asarray(raw["a"])
    if s.ndim != 2 or s.shape[1] != state_dim:
        raise TrainError(f"dataset {where}: states have shape {s.shape}, the networks take "
                         f"(M, {state_dim})")
    if a.ndim != 2 or a.shape[1] != action_dim:
        raise TrainError(f"dataset {where}: actions have shape {a.shape}, the networks emit "
                         f"(M, {action_dim})")
    if len(s) == 0:
        raise TrainError(f"dataset {where} has no transitions")
    return {"s": s.astype(np.float32), "a": a.astype(np.float32),
            "r": np.asarray(raw["r"], np.float32),
            "s_next": np.asarray(raw["s_next"], np.float32),
            "terminated": np.asarray(raw["terminated"], np.float32)}


# --- checkpoints -------------------------------------------------------------------------

def checkpoint_dir(path: str | Path) -> Path | None:
    """The complete checkpoint at `path` (or its ``.old`` twin after an interrupted swap)."""
    p = Path(path)
    for cand in (p, p.with_name(p.name + ".old")):
        if (cand / "config.json").is_file() and (cand / "train_state.pt").is_file():
            return cand
    return None


def save_checkpoint(path: str | Path, actor_weights: list, actor_config: dict[str, Any],
                    config: dict[str, Any], state: dict[str, Any],
                    replay: dict[str, np.ndarray] | None = None) -> Path:
    """Write a checkpoint directory atomically (tmp dir, then renames)."""
    import torch

    from navdata.eval.mlp import save_mlp

    final = Path(path)
    tmp, old = final.with_name(final.name + ".tmp"), final.with_name(final.name + ".old")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    save_mlp(tmp / "actor.safetensors", actor_weights, actor_config)
    write_json(tmp / "config.json", config)
    torch.save(state, tmp / "train_state.pt")
    if replay is not None:
        np.savez(tmp / "replay.npz", **replay)
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)
    return final


def read_checkpoint(path: str | Path) -> tuple[Path, dict[str, Any], dict[str, Any]]:
    """(directory, config.json, train_state) of a checkpoint, or a one-line TrainError."""
    import torch

    d = checkpoint_dir(path)
    if d is None:
        raise TrainError(f"no complete checkpoint at {path} (needs config.json and "
                         "train_state.pt)")
    try:
        config = json.loads((d / "config.json").read_text())
        state = torch.load(d / "train_state.pt", weights_only=True, map_location="cpu")
    except (json.JSONDecodeError, RuntimeError, OSError, EOFError) as e:
        raise TrainError(f"checkpoint {d} is unreadable: {str(e).splitlines()[0]}") from None
    return d, config, state


def check_architecture(found: dict[str, Any], want: dict[str, Any], where: str) -> None:
    """Raise a one-line TrainError naming the first architecture field that differs."""
    for key in sorted(set(found) | set(want)):
        if found.get(key) != want.get(key):
            raise TrainError(f"checkpoint {where} has another architecture: {key} is "
                             f"{found.get(key)!r}, this run builds {want.get(key)!r}")


def config_diff(old: dict[str, Any], new: dict[str, Any], ignore: tuple[str, ...] = ()
                ) -> str | None:
    """First differing key of two flat configs (``None`` when equal)."""
    for key in sorted(set(old) | set(new)):
        if key not in ignore and old.get(key) != new.get(key):
            return f"{key}: {old.get(key)!r} -> {new.get(key)!r}"
    return None


def write_json(path: str | Path, obj: Any) -> None:
    """Write JSON via a temporary file and an atomic rename."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True, default=json_default) + "\n")
    os.replace(tmp, p)


def json_default(x: Any) -> Any:
    """`json.dumps`'s default: numpy scalars and arrays as Python numbers and lists."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")


# --- CLI from dataclasses ----------------------------------------------------------------

def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass (as tyro and cleanrl use them)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs = {}
    for node, nxt in zip(body, body[1:], strict=False):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)):
            docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def add_dataclass_args(parser: Any, cls: type, title: str) -> None:
    """One ``--field-name`` option per field of `cls`, help from its docstring."""
    group = parser.add_argument_group(title)
    docs = field_docs(cls)
    for f in dataclasses.fields(cls):
        flag = "--" + f.name.replace("_", "-")
        default = f.default
        help_ = f"{docs.get(f.name, '')} (default: {default!r})".replace("%", "%%")
        if isinstance(default, bool):
            group.add_argument(flag, dest=f.name, type=_parse_bool, default=default,
                               metavar="BOOL", help=help_)
        else:
            group.add_argument(flag, dest=f.name, type=type(default), default=default,
                               metavar=type(default).__name__.upper(), help=help_)


def from_namespace(cls: type, ns: Any) -> Any:
    """Build `cls` from the argparse namespace filled by `add_dataclass_args`."""
    return cls(**{f.name: getattr(ns, f.name) for f in dataclasses.fields(cls)})


def _parse_bool(text: str) -> bool:
    low = text.lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"not a boolean: {text!r}")
