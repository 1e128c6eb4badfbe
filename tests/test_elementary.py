"""The engine's libm-free elementary functions (twipkit.sim.engine.elementary) against libm,
in ulps of the result, and the loops over them compiled to SIMD code."""

from __future__ import annotations

import math
import re

import numpy as np
from numba import njit

from twipkit.sim.engine import elementary as E


@njit(error_model="numpy")
def _logs(x, out):
    for i in range(x.shape[0]):
        out[i] = E.log_pos(x[i])


@njit(error_model="numpy")
def _atan2s(y, x, out):
    for i in range(x.shape[0]):
        out[i] = E.atan2(y[i], x[i])


@njit(error_model="numpy")
def _turns(n, s, c):
    for i in range(n.shape[0]):
        s[i], c[i] = E.sincos_turns53(n[i])


def _ulps(got, want):
    return np.abs(got - want) / np.spacing(np.abs(want))


def test_log_within_one_ulp_of_libm():
    """fdlibm's log is below 1 ulp of the true value, as is libm's: they differ by at most
    1 ulp. Uniforms in (0, 1], the Box-Muller argument's grid near 0 and 1, both sides of
    1 and 2^k (the reduction's seams) and a wide range of exponents."""
    g = np.random.default_rng(1)
    x = np.concatenate([g.uniform(0.0, 1.0, 100_000), 2.0 ** -53 * np.arange(1, 2000),
                        1.0 - 2.0 ** -53 * np.arange(0, 2000), g.uniform(0.7, 1.5, 50_000),
                        10.0 ** g.uniform(-300, 300, 50_000),
                        np.ldexp(1.0, np.arange(-1000, 1000)),
                        np.nextafter(np.ldexp(1.0, np.arange(-1000, 1000)), 0.0)])
    x = x[x > 0]
    got = np.empty_like(x)
    _logs(x, got)
    want = np.log(x)
    nonzero = want != 0.0
    assert np.all(got[~nonzero] == 0.0)
    assert _ulps(got[nonzero], want[nonzero]).max() <= 1.0


def test_atan2_within_two_ulps_of_libm():
    """The ratio min/max is one rounding (half an ulp) before fdlibm's atan (below 1 ulp):
    at most 2 ulps from libm over all quadrants, magnitudes 1e-5 .. 1e5 and the axes."""
    g = np.random.default_rng(2)
    n = 200_000
    y = g.normal(size=n) * 10.0 ** g.uniform(-5, 5, n)
    x = g.normal(size=n) * 10.0 ** g.uniform(-5, 5, n)
    y = np.concatenate([y, [0.0, 1.0, -1.0, 0.0, 2.0, -3.0, 1.0, 1.0]])
    x = np.concatenate([x, [1.0, 0.0, 0.0, -1.0, 2.0, -3.0, 0.4375, 0.6875]])
    got = np.empty_like(x)
    _atan2s(y, x, got)
    want = np.arctan2(y, x)
    nonzero = want != 0.0
    assert np.all(got[~nonzero] == 0.0)
    assert _ulps(got[nonzero], want[nonzero]).max() <= 2.0
    assert E.atan2(0.0, 0.0) == 0.0


def test_turns_sine_and_cosine_against_libm():
    """sin, cos of 2 pi n 2^-53: the quarter turns exact (0, +-1), and against libm's
    sin(2 pi u) within 1e-15 (libm's own argument 2 pi u is rounded: up to 4.4e-16 of
    angle near a full turn)."""
    g = np.random.default_rng(3)
    n = g.integers(0, 2 ** 53, 200_000, dtype=np.int64)
    quarters = np.array([0, 2 ** 51, 2 ** 52, 3 * 2 ** 51], dtype=np.int64)
    n = np.concatenate([quarters, n, quarters + 1, quarters - 1 + 2 ** 53 * (quarters == 0)])
    s, c = np.empty(n.shape), np.empty(n.shape)
    _turns(n, s, c)
    assert s[:4].tolist() == [0.0, 1.0, 0.0, -1.0]
    assert c[:4].tolist() == [1.0, 0.0, -1.0, 0.0]
    angle = 2.0 * math.pi * (n * 2.0 ** -53)
    np.testing.assert_allclose(s, np.sin(angle), rtol=0, atol=1e-15)
    np.testing.assert_allclose(c, np.cos(angle), rtol=0, atol=1e-15)
    # and a unit circle to rounding
    np.testing.assert_allclose(s * s + c * c, 1.0, rtol=0, atol=4.5e-16)


def test_loops_over_the_functions_vectorise():
    """The point of the module: a loop over lanes that calls them compiles to SIMD
    instructions (vector registers in the loop body), where a libm call would not."""
    x = np.linspace(0.1, 1.0, 64)
    out = np.empty_like(x)
    _logs(x, out)
    asm = next(iter(_logs.inspect_asm().values()))
    # packed double arithmetic (SSE2 mulpd, AVX vmulpd, vfmadd...pd), not only scalar sd
    assert re.search(r"\bv?(mul|add|sub|fmadd\w*)pd\b", asm)
