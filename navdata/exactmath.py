"""Transcendental functions whose bits do not depend on the CPU.

numpy dispatches its float64 ``sin``, ``cos``, ``exp``, ``log``, ``tanh``, ``arctan``,
``arctan2`` and ``power`` ufuncs to per-CPU SIMD code (see
``numpy.lib.introspect.opt_func_info``): on an AVX-512 CPU (``X86_V4``) they run
numpy's own AVX-512 exp/log and Intel's SVML, whose last bits differ from the C
library's; on AVX2 (``X86_V3``) and older CPUs ``sin``/``cos``/``exp``/``log`` give the
C library's bits (checked on numpy 2.4: 0 differences in 200,000 values each) while
``tanh`` has its own AVX2 code. So the same numpy call returns different bits on an
Intel Xeon and on an AMD EPYC, and a last-bit difference that shapes an episode grows
into another episode. Whatever feeds the simulator, the expert or a dataset computes its
transcendental functions here instead:

- `sin`, `cos`, `exp`, `arctan2`: the C library's scalar functions (Python's ``math``), element by
  element. The same bits on every x86-64 CPU (the C library's FMA variant is chosen on
  every x86-64 CPU since 2013), and the bits numpy gives on CPUs without AVX-512, so
  switching to them left every result computed on such a CPU unchanged.
- `fma`: a·b + c rounded once, in exact arithmetic (what a BLAS kernel with FMA computes
  for a 2-term dot product, without depending on which kernel the CPU selects).
- `standard_normal`: Box–Muller from exactly representable uniforms with its own `log`
  and sin/cos polynomials, only + − × ÷ and √ (IEEE-754 correctly rounded), so the same
  bits on any IEEE-754 machine, whatever its C library.

Scalar ``math.*`` calls and numba-compiled code (which calls the same C library, no
fastmath, no FMA contraction) need nothing from here; numba's Intel SVML (used where
``icc_rt`` is installed) would vectorise such loops per CPU, so ``import navdata`` sets
``NUMBA_DISABLE_INTEL_SVML=1`` unless it is set.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

__all__ = ["arctan2", "cos", "exp", "fma", "log_fixed", "sin", "sincos_2pi", "standard_normal"]


def _libm(fn, x: np.ndarray) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    flat = a.ravel().tolist()
    return np.fromiter(map(fn, flat), dtype=np.float64, count=len(flat)).reshape(a.shape)


def sin(x: np.ndarray) -> np.ndarray:
    """Elementwise C-library sin of float64 `x` (any shape)."""
    return _libm(math.sin, x)


def cos(x: np.ndarray) -> np.ndarray:
    """Elementwise C-library cos of float64 `x` (any shape)."""
    return _libm(math.cos, x)


def exp(x: np.ndarray) -> np.ndarray:
    """Elementwise C-library exp of float64 `x` (any shape)."""
    return _libm(math.exp, x)


def arctan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Elementwise C-library atan2 of float64 `y`, `x` (broadcast)."""
    yy, xx = np.broadcast_arrays(np.asarray(y, np.float64), np.asarray(x, np.float64))
    out = map(math.atan2, yy.ravel().tolist(), xx.ravel().tolist())
    return np.fromiter(out, dtype=np.float64, count=yy.size).reshape(yy.shape)


# --- arithmetic-only functions (the same bits on any IEEE-754 machine) -----------------


def fma(a: float, b: float, c: float) -> float:
    """a·b + c rounded once (exact rational arithmetic; ``math.fma`` from Python 3.13)."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))

_LN2 = 0.6931471805599453
"""ln 2, rounded to float64."""
_SQRT2 = 1.4142135623730951
_ATANH = tuple(1.0 / (2 * k + 1) for k in range(12, -1, -1))
"""1/25, 1/23, ..., 1/3, 1: Horner coefficients of atanh(s)/s in s² (|s| <= 0.172, so the
truncation error is below 1e-20)."""
_SIN = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(9, -1, -1))
"""Taylor coefficients of sin(t)/t in t² down to 1 (|t| <= π/4: error below 1e-20)."""
_COS = tuple((-1) ** k / math.factorial(2 * k) for k in range(9, -1, -1))
"""Taylor coefficients of cos(t) in t² down to 1."""


def _horner(coef: tuple[float, ...], z: np.ndarray) -> np.ndarray:
    acc = np.full_like(z, coef[0])
    for c in coef[1:]:
        acc = acc * z + c
    return acc


def log_fixed(x: np.ndarray) -> np.ndarray:
    """Natural log of positive, finite, normal float64 `x`, from + − × ÷ only (within 3
    ulp of the C library's); the exponent and mantissa are split from the bits."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    bits = x.view(np.uint64)
    e = ((bits >> np.uint64(52)) & np.uint64(0x7FF)).astype(np.int64) - 1023
    m = ((bits & np.uint64((1 << 52) - 1)) | np.uint64(1023 << 52)).view(np.float64)  # [1, 2)
    big = m > _SQRT2
    m = np.where(big, m * 0.5, m)  # [√2/2, √2]: exact
    e = e + big
    f = m - 1.0  # exact (Sterbenz)
    s = f / (2.0 + f)
    return e * _LN2 + 2.0 * s * _horner(_ATANH, s * s)


def sincos_2pi(j: np.ndarray, bits: int = 53) -> tuple[np.ndarray, np.ndarray]:
    """(sin, cos) of 2π·j/2^bits for integers 0 <= j < 2^bits (uint64, bits <= 62), from
    + − × only: the quadrant and the position in it come from the integer exactly."""
    j = np.asarray(j, dtype=np.uint64)
    q = (j >> np.uint64(bits - 2)).astype(np.int64)  # quadrant 0..3
    r = (j & np.uint64((1 << (bits - 2)) - 1)).astype(np.float64) * 2.0 ** -(bits - 2)  # [0, 1)
    flip = r > 0.5
    t = np.where(flip, 1.0 - r, r) * (0.5 * math.pi)  # [0, π/4]
    z = t * t
    s0, c0 = t * _horner(_SIN, z), _horner(_COS, z)
    s1, c1 = np.where(flip, c0, s0), np.where(flip, s0, c0)  # sin, cos of r·π/2
    sin_ = np.choose(q, [s1, c1, -s1, -c1])
    cos_ = np.choose(q, [c1, -s1, -c1, s1])
    return sin_, cos_


def standard_normal(k1: np.ndarray, k2: np.ndarray) -> np.ndarray:
    """(N, 2) standard normal pairs (Box–Muller) from 53-bit integers k1, k2 (N,) uint64,
    i.e. the uniforms u1 = 1 − k1/2^53 ∈ (0, 1] and u2 = k2/2^53 ∈ [0, 1): z = r·(cos θ,
    sin θ), r = √(−2 ln u1), θ = 2π u2. The same bits on any IEEE-754 machine."""
    u1 = 1.0 - np.asarray(k1, dtype=np.uint64).astype(np.float64) * 2.0 ** -53  # exact
    r = np.sqrt(-2.0 * log_fixed(u1) + 0.0)  # + 0.0: -0.0 at u1 = 1 becomes 0.0
    s, c = sincos_2pi(k2, 53)
    return np.stack([r * c, r * s], axis=1)
