"""The exact forward pass of weights-only policies: the same float32 bits on every CPU.

A closed-loop episode amplifies a last-bit difference in one action into another
episode within a few hundred steps, so a benchmark that scores weights must compute
them identically everywhere. numpy cannot promise that: its matmul goes to OpenBLAS,
which picks a kernel (and so a summation order) per CPU family and per matrix shape,
and its ``tanh``/``exp`` are SIMD implementations dispatched per CPU. This module fixes
both, and nothing else:

- **Linear layers** (`linear`): ``y[n, j] = (sum_k x[n, k] * w[k, j]) + b[j]`` in float32,
  the products and sums rounded one by one in increasing ``k`` (no fused multiply-add,
  no reassociation: numba compiles without ``fastmath``, and LLVM fuses ``fmul``/``fadd``
  only when asked to). Each row is computed alone, so the bits do not depend on the
  batch size or on a row's position in the batch; there are no threads, so they do not
  depend on the thread count. The inner loop runs over ``j`` (independent outputs), which
  LLVM vectorises without changing any single sum: the same code on AVX2, AVX-512 or
  SSE gives the same bits (`tests/eval/test_eval_exact.py` checks the kernel against a
  numpy reference built only from elementwise float32 ``*`` and ``+``, which IEEE 754
  rounds the same on every CPU, and checks the compiled code has no FMA instruction).
- **Activations** (`tanh32`, `elu32`): computed in float64 from a fixed polynomial
  (`exp64`: Cody–Waite range reduction, a degree-13 Taylor polynomial, an exact power
  of two), using only ``+ - * /`` and comparisons, which are correctly rounded
  everywhere, then rounded once to float32. They agree with the C library's to about
  one float32 ulp; they are not meant to equal numpy's or torch's bit for bit.
  ``relu``, ``leaky_relu`` and ``clip`` are exact in float32 by nature.

Cost: see ``benchmarks/eval_exact.py`` (against the numpy forward, same run).
"""

from __future__ import annotations

import numba as nb
import numpy as np

EVALUATOR_VERSION = "exact-1"
"""Version of the exact forward pass; recorded in every result (`summary.json`). A change
to any bit this module computes is a new version (and re-pinned reference actions)."""

_LN2_HI = 6.93147180369123816490e-01  # ln 2, high 32 bits (exact k * _LN2_HI for |k| < 2^20)
_LN2_LO = 1.90821492927058770002e-10  # ln 2 - _LN2_HI
_INV_LN2 = 1.44269504088896338700e00
_TANH_ONE = 9.0109131783787  # |x| above it: float32 tanh(x) rounds to +-1


@nb.njit(cache=True, nogil=True)
def exp64(x: float) -> float:
    """e**x for |x| <= 700 in float64 from + - * / only (about 1 ulp of float64)."""
    k = np.floor(x * _INV_LN2 + 0.5)
    r = (x - k * _LN2_HI) - k * _LN2_LO  # |r| <= ln2 / 2
    # Taylor series to r^13 / 13!, Horner form: truncation error < 2^-60 for |r| <= 0.347
    p = 1.0 / 6227020800.0
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    p = p * r + 1.0
    p = p * r + 1.0
    # 2**k exactly, by halving/doubling in steps that stay normal
    n = int(k)
    s = 1.0
    step = 2.0 if n > 0 else 0.5
    for _ in range(abs(n)):
        s *= step
    return p * s


@nb.njit(cache=True, nogil=True)
def _expm1_64(x: float) -> float:
    """e**x - 1 for x <= 0, accurate near 0 (series below 2^-5, else exp64 - 1)."""
    if x > -0.03125:
        # series to x^9 / 9!: error < 2^-60 relative for |x| < 2^-5
        p = 1.0 / 362880.0
        p = p * x + 1.0 / 40320.0
        p = p * x + 1.0 / 5040.0
        p = p * x + 1.0 / 720.0
        p = p * x + 1.0 / 120.0
        p = p * x + 1.0 / 24.0
        p = p * x + 1.0 / 6.0
        p = p * x + 0.5
        p = p * x + 1.0
        return p * x
    if x < -40.0:
        return -1.0
    return exp64(x) - 1.0


@nb.njit(cache=True, nogil=True)
def _tanh64(x: float) -> float:
    a = abs(x)
    if a > _TANH_ONE:
        t = 1.0
    else:
        e = _expm1_64(-2.0 * a)  # in (-1, 0]
        t = -e / (e + 2.0)
    return t if x >= 0.0 else -t


@nb.njit(cache=True, nogil=True)
def tanh32(x: np.ndarray) -> None:
    """In place: ``x = tanh(x)`` for a float32 array of any shape (NaN stays NaN)."""
    flat = x.reshape(-1)
    for i in range(flat.size):
        v = flat[i]
        if v == v:
            flat[i] = np.float32(_tanh64(float(v)))


@nb.njit(cache=True, nogil=True)
def elu32(x: np.ndarray) -> None:
    """In place: ``x = x if x > 0 else exp(x) - 1`` (float32)."""
    flat = x.reshape(-1)
    for i in range(flat.size):
        v = flat[i]
        if v <= 0.0:
            flat[i] = np.float32(_expm1_64(float(v)))


@nb.njit(cache=True, nogil=True)
def _linear_row(x: np.ndarray, w: np.ndarray, b: np.ndarray, acc: np.ndarray) -> None:
    """One row: ``acc[j] = (sum_k x[k] * w[k, j]) + b[j]``, the sum in increasing k."""
    for j in range(w.shape[1]):
        acc[j] = np.float32(0.0)
    for k in range(w.shape[0]):
        xk = x[k]
        wk = w[k]
        for j in range(w.shape[1]):  # independent sums: vectorised across j, each in k order
            acc[j] = acc[j] + xk * wk[j]
    for j in range(w.shape[1]):
        acc[j] = acc[j] + b[j]


@nb.njit(cache=True, nogil=True)
def _linear(x, w, b, out):
    """`_linear_row` on four rows at a time (each weight row loaded once for four rows) and
    four k at a time (each partial sum loaded and stored once per four products). The
    additions are the same, in the same order, as `_linear_row`'s: only the loads differ."""
    n_rows, n_in = x.shape
    n_out = w.shape[1]
    n4 = n_rows - n_rows % 4
    k4 = n_in - n_in % 4
    for n in range(0, n4, 4):
        a, c, d, e = out[n], out[n + 1], out[n + 2], out[n + 3]
        for j in range(n_out):
            a[j] = c[j] = d[j] = e[j] = np.float32(0.0)
        for k in range(0, k4, 4):
            a0, a1, a2, a3 = x[n, k], x[n, k + 1], x[n, k + 2], x[n, k + 3]
            c0, c1, c2, c3 = x[n + 1, k], x[n + 1, k + 1], x[n + 1, k + 2], x[n + 1, k + 3]
            d0, d1, d2, d3 = x[n + 2, k], x[n + 2, k + 1], x[n + 2, k + 2], x[n + 2, k + 3]
            e0, e1, e2, e3 = x[n + 3, k], x[n + 3, k + 1], x[n + 3, k + 2], x[n + 3, k + 3]
            w0, w1, w2, w3 = w[k], w[k + 1], w[k + 2], w[k + 3]
            for j in range(n_out):
                u0, u1, u2, u3 = w0[j], w1[j], w2[j], w3[j]
                a[j] = (((a[j] + a0 * u0) + a1 * u1) + a2 * u2) + a3 * u3
                c[j] = (((c[j] + c0 * u0) + c1 * u1) + c2 * u2) + c3 * u3
                d[j] = (((d[j] + d0 * u0) + d1 * u1) + d2 * u2) + d3 * u3
                e[j] = (((e[j] + e0 * u0) + e1 * u1) + e2 * u2) + e3 * u3
        for k in range(k4, n_in):
            wk = w[k]
            a0, c0, d0, e0 = x[n, k], x[n + 1, k], x[n + 2, k], x[n + 3, k]
            for j in range(n_out):
                a[j] = a[j] + a0 * wk[j]
                c[j] = c[j] + c0 * wk[j]
                d[j] = d[j] + d0 * wk[j]
                e[j] = e[j] + e0 * wk[j]
        for j in range(n_out):
            a[j] = a[j] + b[j]
            c[j] = c[j] + b[j]
            d[j] = d[j] + b[j]
            e[j] = e[j] + b[j]
    for n in range(n4, n_rows):
        _linear_row(x[n], w, b, out[n])


def linear(x: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x @ w + b`` in a fixed order: x (N, I), w (I, O) float32 C-contiguous, b (O,).

    Returns (N, O) float32. Row ``n`` of the result depends only on row ``n`` of ``x``.
    """
    x = np.ascontiguousarray(x, np.float32)
    out = np.empty((x.shape[0], w.shape[1]), np.float32)
    _linear(x, w, b, out)
    return out


def reference_linear(x: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The same sums as `linear` from elementwise numpy float32 ``*`` and ``+`` only
    (correctly rounded on every CPU): the oracle the tests hold the kernel to. Slow."""
    x = np.asarray(x, np.float32)
    acc = np.zeros((x.shape[0], w.shape[1]), np.float32)
    for k in range(w.shape[0]):
        acc = acc + x[:, k : k + 1] * w[k][None, :]
    return acc + b[None, :]


def warm() -> None:
    """Compile (or load from numba's cache) every kernel of this module, so that the first
    evaluated step pays no compilation and a sandboxed worker can do it before its limits."""
    x = np.zeros((5, 3), np.float32)
    linear(x, np.zeros((3, 2), np.float32), np.zeros(2, np.float32))
    tanh32(x)
    elu32(x)

