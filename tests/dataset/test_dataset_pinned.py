"""Pinned content of a small dataset of every preset: a change to the bytes a preset
generates (noise, simulator, expert, writer) fails here, and must bump the preset's
version (the rule in navdata/dataset/presets.py)."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from navdata import exactmath
from navdata.dataset import generate
from navdata.dataset.presets import action_noise, episode_key, get_preset, presets

EPISODES = 4
"""Episodes per preset (a universal preset: one per family)."""

PINNED = {
    # preset: (version, frames, content hash of the frames, episodes and stats)
    "corridor-expert-v1": ("1.0.0", 562, "8e57fcf0cd163513"),
    "corridor-noisy-v1": ("1.1.0", 569, "7cb9bf0b5fab728a"),
    "smoke-v1": ("1.0.0", 159, "d7c07765a9d31e0a"),
    "universal-expert-v1": ("1.1.0", 391, "bf5e360d8f10ccaa"),
    "universal-noisy-v1": ("1.1.0", 483, "2c741b748fa6bda0"),
}
"""Made on an AMD EPYC (AVX2, no AVX-512); the same on every CPU by construction."""


def table_digest(t: pa.Table) -> str:
    """sha256 of a table's column names, types and values (independent of the Parquet
    writer's version and options)."""
    h = hashlib.sha256()
    for name in sorted(t.column_names):
        col = t.column(name).combine_chunks()
        h.update(f"{name}:{col.type}\0".encode())
        while pa.types.is_fixed_size_list(col.type) or pa.types.is_list(col.type):
            col = col.flatten()
        if pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
            h.update("\0".join(col.to_pylist()).encode())
        else:
            h.update(np.ascontiguousarray(col.to_numpy(zero_copy_only=False)).tobytes())
    return h.hexdigest()


def dataset_digest(root) -> tuple[str, int]:
    parts = []
    frames = 0
    for sub in ("data", "meta/episodes"):
        for p in sorted((root / sub).glob("**/*.parquet")):
            t = pq.read_table(p)
            parts.append(table_digest(t))
            frames += t.num_rows if sub == "data" else 0
    stats = json.loads((root / "meta" / "stats.json").read_text())
    parts.append(hashlib.sha256(json.dumps(stats, sort_keys=True).encode()).hexdigest())
    return hashlib.sha256("".join(parts).encode()).hexdigest(), frames


def test_every_preset_is_pinned():
    assert sorted(PINNED) == sorted(presets()), "pin a small dataset of every new preset"


@pytest.mark.parametrize("name", sorted(presets()))
def test_small_dataset_of_each_preset_is_pinned(name, tmp_path):
    preset = get_preset(name)
    out = tmp_path / name
    generate(name, EPISODES, out, workers=1, progress=False)
    digest, frames = dataset_digest(out)
    got = (preset.version, frames, digest[:16])
    assert got == PINNED[name], (
        f"{name}: the generated data changed ({got} != {PINNED[name]}): bump the preset's "
        "version (navdata/dataset/presets.py) and re-pin")


def test_action_noise_bits_are_pinned():
    """The noise is + − × ÷ √ only: these bits on every IEEE-754 machine."""
    keys = episode_key(get_preset("corridor-noisy-v1"), np.arange(64, dtype=np.uint64))
    frames = np.arange(64, dtype=np.uint64) * 7
    z = action_noise(keys, frames)
    assert z.shape == (64, 2) and z.dtype == np.float64
    assert hashlib.sha256(z.tobytes()).hexdigest()[:16] == "dd37f7a23bd8f79f"


def test_fixed_log_and_sincos_are_accurate():
    rng = np.random.default_rng(0)
    k = rng.integers(0, 1 << 53, 20_000, dtype=np.uint64)
    u = 1.0 - k.astype(np.float64) * 2.0**-53
    ref = np.array([math.log(v) for v in u])
    assert np.all(np.abs(exactmath.log_fixed(u) - ref) <= 4 * np.spacing(np.abs(ref)))
    s, c = exactmath.sincos_2pi(k)
    th = [2 * math.pi * (int(j) / 2**53) for j in k]
    assert np.abs(s - np.array([math.sin(t) for t in th])).max() < 2e-15
    assert np.abs(c - np.array([math.cos(t) for t in th])).max() < 2e-15
    quarter = np.array([0, 1 << 51, 1 << 52, 3 << 51], np.uint64)
    s, c = exactmath.sincos_2pi(quarter)
    assert np.array_equal(np.abs(s), [0, 1, 0, 1]) and np.array_equal(np.abs(c), [1, 0, 1, 0])
    z = exactmath.standard_normal(k, k[::-1].copy())
    assert abs(z.mean()) < 0.03 and abs(z.std() - 1) < 0.03


def test_libm_functions_are_the_c_library():
    x = np.linspace(-7, 7, 1001).reshape(7, 143)
    for fn, ref in ((exactmath.sin, math.sin), (exactmath.cos, math.cos),
                    (exactmath.exp, math.exp)):
        got = fn(x)
        assert got.shape == x.shape
        assert got.tolist() == [[ref(v) for v in row] for row in x.tolist()]
    y = x[::-1].copy()
    assert exactmath.arctan2(y, x).tolist() == [
        [math.atan2(a, b) for a, b in zip(ra, rb, strict=True)]
        for ra, rb in zip(y.tolist(), x.tolist(), strict=True)]


_OTHER_CPU = """
import sys
sys.path.insert(0, {tests!r})
import tempfile
from pathlib import Path
from test_dataset_pinned import EPISODES, dataset_digest
from navdata.dataset import generate
from navdata.dataset.presets import get_preset
for name in {names!r}:
    with tempfile.TemporaryDirectory() as d:
        generate(name, EPISODES, Path(d) / "ds", workers=1, progress=False)
        digest, frames = dataset_digest(Path(d) / "ds")
    print(name, get_preset(name).version, frames, digest[:16])
"""


def test_other_simd_and_blas_kernels_give_the_pinned_bytes():
    """What another CPU changes, emulated on this one: numpy's SIMD dispatch forced down
    to its baseline (no AVX2 loops) and OpenBLAS forced to a kernel without FMA (on
    HEAD before the fix, the latter alone changed every world with a rotated box)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__ as dispatch
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__ as dispatch
    names = ["universal-noisy-v1", "smoke-v1"]
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=" ".join(dispatch),
               OPENBLAS_CORETYPE="Prescott")
    code = _OTHER_CPU.format(tests=str(Path(__file__).parent), names=names)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=600, check=True).stdout.split("\n")
    got = {ln.split()[0]: tuple(ln.split()[1:]) for ln in out if ln.strip()}
    for name in names:
        version, frames, digest = PINNED[name]
        assert got[name] == (version, str(frames), digest), name
