"""Weights-only submissions: a safetensors file plus a JSON config of a standard MLP.

No submitted code runs: the weights are read with `safetensors.numpy` (no pickle)
and the network is evaluated by the exact forward pass of `navdata.eval.exact` (the same
float32 bits on every CPU, batch size and thread count) — in an evaluation inside the same sandboxed
worker as code submissions (`navdata.eval.sandbox`), so that the same time and memory
limits apply; the config is read first and bounds how many bytes of weights are ever
read (`weights_bound`). The config::

    {"architecture": "mlp", "layers": [40, 256, 256, 256, 2],
     "activation": "relu", "output": "tanh", "inputs": "state"}

``layers`` are the widths from input to output (input 40 = the state, output 2 =
the action); ``activation`` is the hidden nonlinearity (``relu``, ``tanh``,
``leaky_relu``, ``elu``); ``output`` is ``tanh`` (the reference actor) or
``clip`` (clipped to [-1, 1]); ``inputs`` must be ``state``. Optional
``input_scale`` (a number or a list of 40) multiplies the state first.

``"architecture": "history-mlp"`` with ``"history": K`` (2-16) is the same network over the
last K states of each robot, oldest first (``layers[0]`` = 40·K; ``input_scale`` applies to
each of them): a weights-only actor with memory (the leaderboard's *learned with memory*
track). At an episode's first step (after ``reset`` of its env, or on the first call) the
missing past states are copies of the current one, as frame stacking pads. The history of
each env is its own, so actions still depend on nothing but that robot's episode.

Tensors follow torch's ``nn.Linear`` convention: weight ``(out, in)``, bias
``(out,)``. They are matched to layers by the natural order of their names
(``net.0.weight``, ``net.2.weight``, ... or ``l1.weight``, ``l2.weight``, ...),
one ``*.weight`` and one ``*.bias`` with the same prefix per layer.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navdata.eval import exact
from navdata.sim.config import STATE_DIM

ARCHITECTURES = ("mlp", "history-mlp")
MAX_HISTORY = 16
"""Largest ``history`` of a ``history-mlp`` [steps]."""
ACTIVATIONS = ("relu", "tanh", "leaky_relu", "elu")
OUTPUTS = ("tanh", "clip")


class WeightsError(ValueError):
    """A weights-only submission that cannot be loaded (one-line message)."""


def _natural_key(name: str) -> list[Any]:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def _activation(name: str, x: np.ndarray) -> np.ndarray:
    """Apply a hidden activation in place, exactly (`navdata.eval.exact`)."""
    if name == "relu":
        return np.maximum(x, np.float32(0.0), out=x)
    if name == "tanh":
        exact.tanh32(x)
        return x
    if name == "leaky_relu":
        return np.where(x > 0, x, np.float32(0.01) * x)
    exact.elu32(x)
    return x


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
    history = 1
    if arch == "history-mlp":
        history = cfg.get("history")
        if not (isinstance(history, int) and not isinstance(history, bool)
                and 2 <= history <= MAX_HISTORY):
            raise WeightsError(f"config 'history' of a history-mlp must be an integer in "
                               f"[2, {MAX_HISTORY}], got {_short(history)}")
    elif "history" in cfg:
        raise WeightsError("config 'history' needs \"architecture\": \"history-mlp\"")
    if layers[0] != STATE_DIM * history or layers[-1] != 2:
        what = f"{history} x {STATE_DIM}" if history > 1 else f"{STATE_DIM}"
        raise WeightsError(f"MLP must map {what} state inputs to 2 actions, got {layers}")
    for key, allowed in (("activation", ACTIVATIONS), ("output", OUTPUTS), ("inputs", ("state",))):
        if cfg[key] not in allowed:
            raise WeightsError(f"unknown {key} {cfg[key]!r} (supported: {', '.join(allowed)})")
    scale = cfg.get("input_scale", 1.0)
    values = scale if isinstance(scale, list) else [scale]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool)
               and _finite32(v) for v in values):
        raise WeightsError("config 'input_scale' must hold finite numbers (float32 range), "
                           f"got {_short(scale)}")
    return cfg


def _finite32(v: float) -> bool:
    try:
        return math.isfinite(v) and abs(v) <= 3.0e38
    except OverflowError:  # an integer too large for a float
        return False


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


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
        self.history = int(self.config.get("history", 1))
        self._history: np.ndarray | None = None  # (N, K, 40) for a history-mlp
        self._fresh = np.zeros(0, bool)
        if self.history > 1:
            self._history = np.zeros((0, self.history, STATE_DIM), np.float32)

    def reset(self, env_ids: np.ndarray, *, worlds: Any = None, goals: Any = None) -> None:
        if self._history is not None:
            ids = np.asarray(env_ids, np.int64)
            self._fresh[ids[(ids >= 0) & (ids < len(self._fresh))]] = True

    def _stack(self, x: np.ndarray) -> np.ndarray:
        """history-mlp: push this step's (scaled) states; (N, K * 40), oldest first."""
        n = x.shape[0]
        if self._history.shape[0] != n:
            self._history = np.zeros((n, self.history, STATE_DIM), np.float32)
            self._fresh = np.ones(n, bool)
        h = self._history
        h[:, :-1] = h[:, 1:].copy()
        h[:, -1] = x
        if self._fresh.any():
            h[self._fresh] = x[self._fresh, None, :]
            self._fresh[:] = False
        return h.reshape(n, -1)  # a view: exact.linear only reads it

    batch_invariant = True
    """Actions are a pure function of each env's own states (this step's, and for a
    history-mlp its episode's last K): the same bits for any batch, CPU and thread count
    (`navdata.eval.exact`)."""

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        x = np.asarray(obs["state"], np.float32) * self._scale
        if self._history is not None:
            x = self._stack(x)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(self.weights):
            x = exact.linear(x, w, b)
            if i < last:
                x = _activation(self.config["activation"], x)
        if self.config["output"] == "tanh":
            exact.tanh32(x)
            return x
        return np.clip(x, np.float32(-1.0), np.float32(1.0))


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


CONFIG_MAX_BYTES = 1 << 20
"""Largest weights config file read [bytes]."""
WEIGHTS_MAX_BYTES = 256 << 20
"""Default bound of a weights file [bytes] (`SandboxConfig.copy_limit` in evaluations)."""


def read_config(cpath: Path) -> dict[str, Any]:
    from navdata.eval.snapshot import SnapshotError, read_bounded

    try:
        raw = read_bounded(cpath, CONFIG_MAX_BYTES)
    except SnapshotError as e:
        raise WeightsError(f"weights config: {e}") from None
    try:
        return check_config(json.loads(raw.decode()))
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as e:
        raise WeightsError(f"weights config {cpath} is not valid JSON: {e}") from None


def weights_bound(cfg: Mapping[str, Any], max_bytes: int) -> int:
    """Largest acceptable weights file for `cfg` [bytes]: float32 tensors of its layers
    (float64 fits too) plus a header, and never more than `max_bytes`."""
    expected = sum(4 * (a * b + b) for a, b in zip(cfg["layers"][:-1], cfg["layers"][1:],
                                                    strict=True))
    if expected > max_bytes:
        raise WeightsError(f"config 'layers' {cfg['layers']} need {expected} bytes of "
                           f"weights, more than the limit of {max_bytes} bytes")
    return min(2 * expected + (1 << 20), max_bytes)


def _read_weights(wpath: Path, cfg: Mapping[str, Any], max_bytes: int) -> bytes:
    from navdata.eval.snapshot import SnapshotError, read_bounded

    bound = weights_bound(cfg, max_bytes)
    try:
        return read_bounded(wpath, bound)
    except SnapshotError as e:
        if "larger than" in str(e):
            raise WeightsError(f"weights file {wpath} is larger than the {bound} bytes the "
                               "config's layers allow") from None
        raise WeightsError(f"weights file: {e}") from None


def weights_hash(blob: bytes, cfg: Mapping[str, Any]) -> str:
    h = hashlib.sha256(hashlib.sha256(blob).digest())
    h.update(json.dumps(dict(cfg), sort_keys=True).encode())
    return h.hexdigest()


def _paths(weights_path: str | Path, config_path: str | Path | None) -> tuple[Path, Path]:
    wpath = Path(weights_path)
    cpath = Path(config_path) if config_path is not None else default_config_path(wpath)
    for p, what in ((wpath, "weights file"), (cpath, "weights config")):
        if not p.is_file():
            raise WeightsError(f"{what} not found: {p}")
    return wpath, cpath


def load_weights_policy(
    weights_path: str | Path, config_path: str | Path | None = None, *,
    max_bytes: int = WEIGHTS_MAX_BYTES,
) -> tuple[MLPPolicy, str]:
    """Load a weights-only submission; return (policy, policy_hash). The config is read
    first (at most `CONFIG_MAX_BYTES`), then the weights file, bounded by what the config's
    layers need (`weights_bound`): never more than that is read."""
    from safetensors import SafetensorError
    from safetensors.numpy import load as st_load

    wpath, cpath = _paths(weights_path, config_path)
    cfg = read_config(cpath)
    blob = _read_weights(wpath, cfg, max_bytes)
    try:
        tensors = st_load(blob)
    except (SafetensorError, ValueError) as e:
        raise WeightsError(f"{wpath} is not a valid safetensors file: {e}") from None
    tensors = {k: np.asarray(v, dtype=np.float32) for k, v in tensors.items()}
    policy = MLPPolicy(match_tensors(tensors, cfg["layers"]), cfg)
    return policy, weights_hash(blob, cfg)


def snapshot_weights(weights_path: Path, config_path: Path, dest: Path, max_bytes: int) -> str:
    """Copy a weights submission (bounded reads) into `dest` as ``actor.safetensors`` +
    ``actor.json``; return its hash (the same as `load_weights_policy`'s)."""
    cfg = read_config(config_path)
    blob = _read_weights(weights_path, cfg, max_bytes)
    dest.mkdir(mode=0o755)
    for name, data in (("actor.safetensors", blob),
                       ("actor.json", json.dumps(cfg, sort_keys=True).encode())):
        (dest / name).write_bytes(data)
        (dest / name).chmod(0o644)
    return weights_hash(blob, cfg)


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
