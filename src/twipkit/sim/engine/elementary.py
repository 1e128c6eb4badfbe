"""Elementary functions without libm calls, for the engine's loops over lanes.

numba calls libm for ``math.log``, ``math.sin``, ``math.cos`` and ``math.atan2`` (no SVML
here), one call per lane, and a call stops LLVM from vectorising the loop around it. These
are the same algorithms written as straight-line arithmetic, branch-free (selects, not
branches), so a loop over lanes that uses them compiles to SIMD code:

* :func:`sincos`: Cody-Waite reduction by pi/2 in three parts, fdlibm's ``__kernel_sin``
  and ``__kernel_cos`` polynomials on [-pi/4, pi/4], the quadrant by selects;
* :func:`sincos_turns53`: sin and cos of ``2 pi n 2^-53`` for an integer n (the
  Box-Muller angle of :mod:`twipkit.sim.engine.rng`), reduced exactly in integers;
* :func:`log_pos`: fdlibm's ``__ieee754_log`` for a positive normal number (the
  exponent and mantissa taken from the bits);
* :func:`atan2`: fdlibm's ``atan`` reduction and polynomial on [0, 1], the octant by
  selects.

Each is within about 1 ulp of libm (tests/test_elementary.py measures it); none is
exactly libm's rounding. Compiled callers inline them through LLVM
(:func:`twipkit.sim.engine.jit.inlined`), each compiled with its caller's fastmath flags
(an IEEE caller's code is IEEE, a fastmath caller's may fuse multiply-adds)."""

from __future__ import annotations

import math
import struct
from typing import Any

import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from twipkit.sim.engine.jit import inlined

__all__ = ["atan2", "log_pos", "sincos", "sincos_turns53"]


@intrinsic
def _bits(typingctx: Any, x: Any) -> Any:
    """The IEEE-754 bits of a float64, as an int64 (a bit cast)."""
    if x != types.float64:
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx: Any, i: Any) -> Any:
    """The float64 of IEEE-754 bits given as an int64 (a bit cast)."""
    if i != types.int64:
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


if numba.config.DISABLE_JIT:      # the plain path (the same functions in Python)
    def _bits(x: float) -> int:
        return struct.unpack("<q", struct.pack("<d", float(x)))[0]

    def _from_bits(i: int) -> float:
        return struct.unpack("<d", struct.pack("<q", int(i)))[0]


_inline = inlined(python={"error_model": "numpy"})


# --------------------------------------------------------------------------- sin, cos
@_inline
def _kernel_sincos(r: float) -> tuple[float, float]:
    """(sin r, cos r) for |r| <= pi/4: fdlibm's __kernel_sin / __kernel_cos polynomials
    (below 1 ulp there)."""
    z = r * r
    s = r + (z * r) * (-1.66666666666666324348e-01 + z * (
        8.33333333332248946124e-03 + z * (-1.98412698298579493134e-04 + z * (
            2.75573137070700676789e-06 + z * (-2.50507602534068634195e-08
                                              + z * 1.58969099521155010221e-10)))))
    cr = z * (4.16666666666666019037e-02 + z * (-1.38888888888741095749e-03 + z * (
        2.48015872894767294178e-05 + z * (-2.75573143513906633035e-07 + z * (
            2.08757232129817482790e-09 + z * -1.13596475577881948265e-11)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * cr)
    return s, c


@_inline
def _quadrant(s: float, c: float, q: float) -> tuple[float, float]:
    """(sin, cos) of r + q pi/2 from (sin r, cos r), q in {0, 1, 2, 3}, by selects."""
    odd = (q == 1.0) | (q == 3.0)
    sv = c if odd else s
    cv = s if odd else c
    sv = -sv if q >= 2.0 else sv
    cv = -cv if (q == 1.0) | (q == 2.0) else cv
    return sv, cv


@inlined(error_model="numpy")
def sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x) without a libm call: branch-free, so loops over it vectorise.

    Cody-Waite reduction by pi/2 in three parts (exact for |x| < 1e6 rad), fdlibm's
    __kernel_sin/__kernel_cos polynomials on [-pi/4, pi/4] (below 1 ulp there), the
    quadrant chosen by selects. Measured against libm: at most 1.2e-16 absolute on
    |x| <= 20, 1e-15 on |x| <= 1e5 (tests/test_compiled.py); meaningless beyond 1e6
    rad. NaN and inf give non-finite values (a diverging robot is still caught).
    """
    k = math.floor(x * 0.6366197723675814 + 0.5)
    r = ((x - k * 1.57079632673412561417e+00) - k * 6.07710050630396597660e-11) \
        - k * 2.02226624879595063154e-21
    s, c = _kernel_sincos(r)
    return _quadrant(s, c, k - 4.0 * math.floor(k * 0.25))


_TWO_PI_HI = 6.283185307179586              # 2 pi = _TWO_PI_HI + _TWO_PI_LO
_TWO_PI_LO = 2.4492935982947064e-16


@inlined(error_model="numpy")
def sincos_turns53(n: int) -> tuple[float, float]:
    """(sin, cos) of the angle ``2 pi n 2^-53`` for an integer 0 <= n < 2^53 (int64).

    The nearest quarter turn q is taken off in integers, so the remainder ``n - q 2^51``
    (a fraction of a turn in [-1/8, 1/8)) is exact; its angle is one product with 2 pi in
    two parts, within [-pi/4, pi/4] for the polynomials.
    """
    q = (n + (1 << 50)) >> 51
    r = float(n - (q << 51)) * 2.0 ** -53
    x = r * _TWO_PI_HI + r * _TWO_PI_LO
    s, c = _kernel_sincos(x)
    return _quadrant(s, c, float(q & 3))


# --------------------------------------------------------------------------- log
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01


@inlined(error_model="numpy")
def log_pos(x: float) -> float:
    """Natural logarithm of a positive normal float (fdlibm's __ieee754_log, below 1 ulp),
    branch-free: zero, negative, subnormal, inf and NaN arguments are not handled."""
    bits = _bits(x)
    hx = bits >> 32
    lx = bits & 0xFFFFFFFF
    k = (hx >> 20) - 1023
    hx = hx & 0x000FFFFF
    i = (hx + 0x95F64) & 0x100000
    # x (or x / 2) with its mantissa, in [sqrt(2)/2, sqrt(2))
    xn = _from_bits(((hx | (i ^ 0x3FF00000)) << 32) | lx)
    k = k + (i >> 20)
    f = xn - 1.0
    s = f / (2.0 + f)
    dk = float(k)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    big = ((hx - 0x6147A) | (0x6B851 - hx)) > 0
    R = t2 + t1
    hfsq = 0.5 * f * f
    a = dk * _LN2_HI - ((hfsq - (s * (hfsq + R) + dk * _LN2_LO)) - f)
    b = dk * _LN2_HI - ((s * (f - R) - dk * _LN2_LO) - f)
    return a if big else b


# --------------------------------------------------------------------------- atan2
_AT = (3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01,
       -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02,
       6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02,
       -3.65315727442169155270e-02, 1.62858201153657823623e-02)
_ATAN_HALF_HI, _ATAN_HALF_LO = 4.63647609000806093515e-01, 2.26987774529616870924e-17
_ATAN_ONE_HI, _ATAN_ONE_LO = 7.85398163397448278999e-01, 3.06161699786838301793e-17
_PIO2_HI, _PIO2_LO = 1.57079632679489655800e+00, 6.12323399573676603587e-17
_PI_HI, _PI_LO = 3.1415926535897931160e+00, 1.2246467991473531772e-16


@inlined(error_model="numpy")
def atan2(y: float, x: float) -> float:
    """atan2(y, x) in [-pi, pi] without a libm call, branch-free: fdlibm's atan of
    ``t = min(|x|, |y|) / max(|x|, |y|)`` in [0, 1] (its reductions at 7/16 and 11/16,
    below 1 ulp), then ``pi/2 - a`` when |y| > |x|, ``pi - a`` when x < 0, and y's sign.
    atan2(0, 0) is 0; the sign of a zero y is not kept (+0 for -0)."""
    ax, ay = abs(x), abs(y)
    swap = ay > ax
    num = ax if swap else ay
    den = ay if swap else ax
    t = num / den if den > 0.0 else 0.0
    mid = t >= 0.4375
    high = t >= 0.6875
    tr = ((t - 1.0) / (t + 1.0)) if high else (((2.0 * t - 1.0) / (2.0 + t)) if mid else t)
    hi = _ATAN_ONE_HI if high else _ATAN_HALF_HI
    lo = _ATAN_ONE_LO if high else _ATAN_HALF_LO
    z = tr * tr
    w = z * z
    s1 = z * (_AT[0] + w * (_AT[2] + w * (_AT[4] + w * (_AT[6] + w * (_AT[8]
                                                                     + w * _AT[10])))))
    s2 = w * (_AT[1] + w * (_AT[3] + w * (_AT[5] + w * (_AT[7] + w * _AT[9]))))
    a = (hi - ((tr * (s1 + s2) - lo) - tr)) if mid else (tr - tr * (s1 + s2))
    a = ((_PIO2_HI - a) + _PIO2_LO) if swap else a
    a = ((_PI_HI - a) + _PI_LO) if x < 0.0 else a
    return -a if y < 0.0 else a
