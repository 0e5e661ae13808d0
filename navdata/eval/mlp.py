"""Weights-only submissions: a safetensors file plus a JSON config of a standard MLP.

No submitted code runs: the weights are read with `safetensors.numpy` (no pickle)
and the network is evaluated in-process with numpy. The config::

    {"architecture": "mlp", "layers": [40, 256, 256, 256, 2],
     "activation": "relu", "output": "tanh", "inputs": "state"}

``layers`` are the widths from input to output (input 40 = the state, output 2 =
the action); ``activation`` is the hidden nonlinearity (``relu``, ``tanh``,
``leaky_relu``, ``elu``); ``output`` is ``tanh`` (the reference actor) or
``clip`` (clipped to [-1, 1]); ``inputs`` must be ``state``. Optional
``input_scale`` (a number or a list of 40) multiplies the state first.

Tensors follow torch's ``nn.Linear`` convention: weight ``(out, in)``, bias
``(out,)``. They are matched to layers by the natural order of their names
(``net.0.weight``, ``net.2.weight``, ... or ``l1.weight``, ``l2.weight``, ...),
one ``*.weight`` and one ``*.bias`` with the same prefix per layer.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navdata.sim.config import STATE_DIM

ARCHITECTURES = ("mlp",)
ACTIVATIONS = ("relu", "tanh", "leaky_relu", "elu")
OUTPUTS = ("tanh", "clip")


class WeightsError(ValueError):
    """A weights-only submission that cannot be loaded (one-line message)."""


def _natural_key(name: str) -> list[Any]:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def _activation(name: str, x: np.ndarray) -> np.ndarray:
    if name == "relu":
        return np.maximum(x, 0.0, out=x)
    if name == "tanh":
        return np.tanh(x, out=x)
    if name == "leaky_relu":
        return np.where(x > 0, x, 0.01 * x)
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0.0)))


def check_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Validate an MLP config; return it with defaults filled in."""
    if not isinstance(config, Mapping):
        raise WeightsError("weights config is not a JSON object")
    arch = config.get("architecture")
    if arch not in ARCHITECTURES:
        raise WeightsError(f"unknown architecture {arch!r} (supported: {', '.join(ARCHITECTURES)})")
    cfg = {"activation": "relu", "output": "tanh", "inputs": "state", **dict(config)}
    layers = cfg.get("layers")
    if not (isinstance(layers, list) and len(layers) >= 2
            and all(isinstance(w, int) and w > 0 for w in layers)):
        raise WeightsError(f"config 'layers' must be a list of >= 2 positive ints, got {layers!r}")
    if layers[0] != STATE_DIM or layers[-1] != 2:
        raise WeightsError(f"MLP must map {STATE_DIM} state inputs to 2 actions, got {layers}")
    for key, allowed in (("activation", ACTIVATIONS), ("output", OUTPUTS), ("inputs", ("state",))):
        if cfg[key] not in allowed:
            raise WeightsError(f"unknown {key} {cfg[key]!r} (supported: {', '.join(allowed)})")
    return cfg


class MLPPolicy:
    """A numpy MLP actor (implements `navdata.policy.Policy`, not privileged)."""

    privileged = False

    def __init__(self, weights: Sequence[tuple[np.ndarray, np.ndarray]], config: Mapping[str, Any]):
        self.config = check_config(config)
        self.weights = [(np.ascontiguousarray(w.T, np.float32), np.asarray(b, np.float32))
                        for w, b in weights]
        scale = self.config.get("input_scale", 1.0)
        self._scale = np.asarray(scale, np.float32)
        if self._scale.shape not in ((), (STATE_DIM,)):
            raise WeightsError(f"config 'input_scale' must be a number or {STATE_DIM} numbers")

    def reset(self, env_ids: np.ndarray, *, worlds: Any = None, goals: Any = None) -> None:
        return None

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        x = np.asarray(obs["state"], np.float32) * self._scale
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(self.weights):
            x = x @ w
            x += b
            if i < last:
                x = _activation(self.config["activation"], x)
        return np.tanh(x) if self.config["output"] == "tanh" else np.clip(x, -1.0, 1.0)


def match_tensors(tensors: Mapping[str, np.ndarray], layers: Sequence[int]) -> list[tuple]:
    """Pair ``*.weight``/``*.bias`` tensors with layers; check every shape."""
    weights = sorted((k for k in tensors if k.endswith("weight")), key=_natural_key)
    want = len(layers) - 1
    if len(weights) != want:
        raise WeightsError(
            f"safetensors file has {len(weights)} weight tensors, config 'layers' needs {want}"
        )
    out = []
    for i, wname in enumerate(weights):
        bname = wname[: -len("weight")] + "bias"
        if bname not in tensors:
            raise WeightsError(f"safetensors file has {wname!r} but no {bname!r}")
        w, b = tensors[wname], tensors[bname]
        shape = (layers[i + 1], layers[i])
        if w.shape != shape or b.shape != (layers[i + 1],):
            raise WeightsError(
                f"tensor {wname!r} has shape {tuple(w.shape)} (bias {tuple(b.shape)}), "
                f"config layer {i} needs {shape} (bias ({layers[i + 1]},))"
            )
        if not (np.isfinite(w).all() and np.isfinite(b).all()):
            raise WeightsError(f"tensor {wname!r} or its bias contains NaN or Inf")
        out.append((w, b))
    extra = set(tensors) - set(weights) - {n[: -len("weight")] + "bias" for n in weights}
    if extra:
        raise WeightsError(f"safetensors file has unexpected tensors {sorted(extra)[:3]}")
    return out


def default_config_path(weights_path: Path) -> Path:
    """``model.safetensors`` → ``model.json`` beside it."""
    return weights_path.with_suffix(".json")


def load_weights_policy(
    weights_path: str | Path, config_path: str | Path | None = None
) -> tuple[MLPPolicy, str]:
    """Load a weights-only submission; return (policy, policy_hash)."""
    from safetensors import SafetensorError
    from safetensors.numpy import load as st_load

    wpath = Path(weights_path)
    cpath = Path(config_path) if config_path is not None else default_config_path(wpath)
    for p, what in ((wpath, "weights file"), (cpath, "weights config")):
        if not p.is_file():
            raise WeightsError(f"{what} not found: {p}")
    try:
        config = json.loads(cpath.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise WeightsError(f"weights config {cpath} is not valid JSON: {e}") from None
    cfg = check_config(config)
    expected = sum(4 * (a * b + b) for a, b in zip(cfg["layers"][:-1], cfg["layers"][1:],
                                                    strict=True))
    size = wpath.stat().st_size
    if size > 2 * expected + (1 << 20):  # float32 tensors plus a header; float64 fits too
        raise WeightsError(f"{wpath} is {size} bytes, far more than the config's "
                           f"{expected} bytes of float32 weights")
    blob = wpath.read_bytes()
    try:
        tensors = st_load(blob)
    except (SafetensorError, ValueError) as e:
        raise WeightsError(f"{wpath} is not a valid safetensors file: {e}") from None
    tensors = {k: np.asarray(v, dtype=np.float32) for k, v in tensors.items()}
    policy = MLPPolicy(match_tensors(tensors, cfg["layers"]), cfg)
    h = hashlib.sha256(hashlib.sha256(blob).digest())
    h.update(json.dumps(cfg, sort_keys=True).encode())
    return policy, h.hexdigest()


def save_mlp(path: str | Path, weights: Sequence[tuple[np.ndarray, np.ndarray]],
             config: Mapping[str, Any]) -> Path:
    """Write ``path`` (safetensors, tensors ``layers.{i}.weight/bias``) and its JSON config."""
    from safetensors.numpy import save_file

    path = Path(path)
    cfg = check_config(config)
    tensors = {}
    for i, (w, b) in enumerate(weights):
        tensors[f"layers.{i}.weight"] = np.ascontiguousarray(w, np.float32)
        tensors[f"layers.{i}.bias"] = np.ascontiguousarray(b, np.float32)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_file(tensors, str(path))
    default_config_path(path).write_text(json.dumps(cfg, indent=2, sort_keys=True) + "\n")
    return path


def random_mlp_weights(layers: Sequence[int], seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Seeded torch-style uniform(±1/sqrt(fan_in)) init, for tests and benchmarks."""
    rng = np.random.default_rng(seed)
    out = []
    for fan_in, fan_out in zip(layers[:-1], layers[1:], strict=True):
        bound = 1.0 / np.sqrt(fan_in)
        out.append((rng.uniform(-bound, bound, (fan_out, fan_in)).astype(np.float32),
                    rng.uniform(-bound, bound, fan_out).astype(np.float32)))
    return out
