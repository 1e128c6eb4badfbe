"""Counter-based random numbers for the compiled sensor laws: Philox4x32-10 and Box-Muller.

A sensor's noise is a pure function of (its key, the sample index, its stream, the robot's
word): no generator state is carried, so each robot's noise is computed where its sensor
samples, inside the compiled tick loop, and is the same whatever batch the robot runs in.

* **Generator**: Philox4x32-10 (J. K. Salmon, M. A. Moraes, R. O. Dror and D. E. Shaw,
  "Parallel random numbers: as easy as 1, 2, 3", SC '11, 2011, doi:10.1145/2063384.2063405;
  the Random123 library's ``philox4x32_R(10, ctr, key)``, cuRAND's default Philox): a
  128-bit counter ``(c0, c1, c2, c3)`` of four 32-bit words and a 64-bit key ``(k0, k1)``
  give four 32-bit words. Its rounds are 32 x 32 -> 64-bit products, which SIMD units
  compute natively (Philox4x64's 64 x 64 -> 128-bit products are emulated from four
  32-bit ones: about 3.7 times the cost per call). tests/test_rng.py checks it against
  Random123's published known-answer vectors and a plain-Python transcription.
* **Key**: 96 bits from the seed (:func:`stream_keys`): its low 64 bits are the Philox key
  (low word first), its high 32 bits the counter's ``c3``.
* **Counter**: ``c0`` the sensor's sample index (0 for its first sample), low 32 bits;
  ``c1 = (sample >> 32) * 8 + stream * 2 + pair``, with the stream the sensor kind (0
  accelerometer, 1 gyro, 2 tilt sensor) and ``pair`` 0 or 1 (a sample's first or second
  pair of normals); ``c2`` the robot's word (its index in the batch for a sensor seeded
  once for the batch, 0 for per-robot seeds); ``c3`` the key's high 32 bits.
* **Normals**: each call's four words make one pair of standard normals by the Box-Muller
  transform (G. E. P. Box and M. E. Muller, "A note on the generation of random normal
  deviates", Ann. Math. Statist. 29, 1958): ``a = w0 + 2^32 w1`` and ``b = w2 + 2^32 w3``
  give ``u1 = (a >> 11 + 1) 2^-53`` in (0, 1] and ``u2 = (b >> 11) 2^-53`` in [0, 1), then
  ``r = sqrt(-2 ln u1)``, ``z0 = r cos(2 pi u2)``, ``z1 = r sin(2 pi u2)``: exact normals up
  to rounding, from 53-bit uniforms. A sample's four normals are pair 0's (z0, z1) and
  pair 1's (z2, z3); each sensor computes only the pairs it uses (an accelerometer z0, z1;
  a gyro z0, z1 for its bias walk and z2, z3 for its noise; a tilt sensor z0).

These functions are compiled without fastmath, so the words are exact integers. The
logarithm, sine and cosine are not libm's but :mod:`twipkit.sim.engine.elementary`'s
(fdlibm's algorithms as straight-line arithmetic, within about 1 ulp of libm), so that
:func:`normals_lanes`, which computes a block of robots' normals at once, compiles to SIMD
code; the angle ``2 pi u2`` is reduced exactly, in integers. The same IEEE operations run
whether a robot's lane is in a SIMD register or not, so a robot's normals do not depend on
its lane or its batch, bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from twipkit.sim.engine.compiled import _borrow
from twipkit.sim.engine.elementary import log_pos, sincos_turns53
from twipkit.sim.engine.jit import compiled_callers, inlined

__all__ = ["normals4", "normals_lanes", "normals_rows", "philox4x32", "stream_keys"]

_M0 = np.uint64(0xD2511F53)      # Philox4x32 multipliers (Salmon et al. 2011)
_M1 = np.uint64(0xCD9E8D57)
_W0 = np.uint64(0x9E3779B9)      # key schedule (Weyl) increments
_W1 = np.uint64(0xBB67AE85)
_LO32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_S11 = np.uint64(11)
_TWO_M53 = 2.0 ** -53
_MAX_SAMPLE = 2 ** 61           # c1 holds the sample index's high bits times 8


@inlined(python={"error_model": "numpy"})
def _round(c0: np.uint64, c1: np.uint64, c2: np.uint64, c3: np.uint64, k0: np.uint64,
           k1: np.uint64) -> tuple[np.uint64, np.uint64, np.uint64, np.uint64]:
    """One Philox4x32 round under the round key (k0, k1): 32-bit words held in uint64, the
    32 x 32-bit products exact in 64 bits (high half, low half)."""
    p0 = _M0 * c0
    p1 = _M1 * c2
    return (p1 >> _S32) ^ c1 ^ k0, p1 & _LO32, (p0 >> _S32) ^ c3 ^ k1, p0 & _LO32


@inlined(python={"error_model": "numpy"})
def _bump(k0: np.uint64, k1: np.uint64) -> tuple[np.uint64, np.uint64]:
    """The next round key: the Weyl increments, modulo 2^32."""
    return (k0 + _W0) & _LO32, (k1 + _W1) & _LO32


@inlined(python={"error_model": "numpy"})
def philox4x32(c0: np.uint64, c1: np.uint64, c2: np.uint64, c3: np.uint64, k0: np.uint64,
               k1: np.uint64) -> tuple[np.uint64, np.uint64, np.uint64, np.uint64]:
    """Philox4x32-10 of counter (c0, c1, c2, c3) under key (k0, k1): four 32-bit words
    (each argument a 32-bit word held in a uint64).

    The ten rounds are written out (the key bumped by the Weyl increments between them):
    a loop over the rounds inside a loop over lanes would keep the lane loop from
    vectorising (LLVM vectorises innermost loops only)."""
    c0, c1, c2, c3 = _round(c0, c1, c2, c3, k0, k1)
    k0, k1 = _bump(k0, k1)
    c0, c1, c2, c3 = _round(c0, c1, c2, c3, k0, k1)
    k0, k1 = _bump(k0, k1)
    c0, c1, c2, c3 = _round(c0, c1, c2, c3, k0, k1)
    k0, k1 = _bump(k0, k1)
    c0, c1, c2, c3 = _round(c0, c1, c2, c3, k0, k1)
    k0, k1 = _bump(k0, k1)
    c0, c1, c2, c3 = _round(c0, c1, c2, c3, k0, k1)
    k0, k1 = _bump(k0, k1)
    c0, c1, c2, c3 = _round(c0, c1, c2, c3, k0, k1)
    k0, k1 = _bump(k0, k1)
    c0, c1, c2, c3 = _round(c0, c1, c2, c3, k0, k1)
    k0, k1 = _bump(k0, k1)
    c0, c1, c2, c3 = _round(c0, c1, c2, c3, k0, k1)
    k0, k1 = _bump(k0, k1)
    c0, c1, c2, c3 = _round(c0, c1, c2, c3, k0, k1)
    k0, k1 = _bump(k0, k1)
    return _round(c0, c1, c2, c3, k0, k1)


@inlined(python={"error_model": "numpy"})
def _pair(key: np.uint64, key_hi: np.uint64, sample: np.uint64, stream: np.uint64,
          pair: np.uint64, robot: np.uint64) -> tuple[float, float]:
    """The normal pair ``pair`` (0 or 1) of one sample (module docstring): the counter
    ``(sample low word, (sample >> 32) * 8 + stream * 2 + pair, robot, key_hi)`` under the
    key's low 64 bits, its four words Box-Muller'd."""
    a, b = _words(key, key_hi, sample, stream, pair, robot)
    return _box_muller(a, b)


@inlined(python={"error_model": "numpy"})
def _words(key: np.uint64, key_hi: np.uint64, sample: np.uint64, stream: np.uint64,
           pair: np.uint64, robot: np.uint64) -> tuple[np.uint64, np.uint64]:
    """The generator's part of :func:`_pair`: its four words as the two 64-bit words
    ``(w0 + 2^32 w1, w2 + 2^32 w3)`` that :func:`_box_muller` transforms."""
    c1 = ((sample >> _S32) << np.uint64(3)) | (stream << np.uint64(1)) | pair
    # (every word masked to 32 bits, so that LLVM uses 32 x 32-bit SIMD products)
    w0, w1, w2, w3 = philox4x32(sample & _LO32, c1 & _LO32, robot & _LO32, key_hi & _LO32,
                                key & _LO32, key >> _S32)
    return w0 | (w1 << _S32), w2 | (w3 << _S32)


@inlined(python={"error_model": "numpy"})
def _box_muller(a: np.uint64, b: np.uint64) -> tuple[float, float]:
    """The normal pair of two words (module docstring), without libm calls: u1 is taken
    as the integer ``m = (a >> 11) + 1`` (u1 = m 2^-53, exact), the angle as the integer
    ``b >> 11`` turns of 2^-53 (reduced exactly, :func:`~twipkit.sim.engine.elementary.
    sincos_turns53`)."""
    u1 = float(np.int64(a >> _S11) + 1) * _TWO_M53
    r = math.sqrt(-2.0 * log_pos(u1))
    s, c = sincos_turns53(np.int64(b >> _S11))
    return r * c, r * s


@njit(cache=True, error_model="numpy", fastmath=False)
def normals4(k0: np.uint64, k1: np.uint64, sample: np.int64, stream: np.int64,
             robot: np.uint64, z: np.ndarray, pairs: np.int64 = 3) -> None:
    """The four standard normals of one sample into ``z[0:4]`` (module docstring), for the
    key row ``(k0, k1, robot)`` of :func:`stream_keys` (k0 the key's low 64 bits, k1 its
    high 32).

    ``pairs``: which Box-Muller pairs to compute (bit 0: z0, z1; bit 1: z2, z3), the others
    left as they are: a sensor that uses only some of its block skips the rest (the values
    it uses do not change).
    """
    s, st = np.uint64(sample), np.uint64(stream)
    if pairs & 1:
        z[0], z[1] = _pair(k0, k1, s, st, np.uint64(0), robot)
    if pairs & 2:
        z[2], z[3] = _pair(k0, k1, s, st, np.uint64(1), robot)


@njit(cache=True, error_model="numpy", fastmath=False)
def normals_lanes(NK: np.ndarray, NS: np.ndarray, stream: int, i0: int, nl: int,
                  Z: np.ndarray, q: np.ndarray, pairs: int = 3) -> None:
    """The four normals of the next sample of sensor ``stream`` of robots i0 .. i0+nl-1,
    ``Z[j, lane]`` for robot i0 + lane: :func:`normals4` at each robot's key
    ``NK[stream, :, i]`` (layout.NK_*) and sample index ``NS[stream, i]``, for a block of
    robots at once (loops over the lanes, the generator and the transform inlined and
    free of libm calls, so that they compile to SIMD code). ``pairs`` as in
    :func:`normals4` (3 or 1: rows 2, 3 left as they are when 1)."""
    # the lanes' counters and keys into the rows of ``q`` (4, >= nl) uint64 first (scratch
    # for them, then for the generator's words)
    NK, NS, Z, q = _borrow(NK), _borrow(NS), _borrow(Z), _borrow(q)   # (no counts)
    for lane in range(nl):
        i = np.uint64(i0 + lane)    # (unsigned: no wrap-around, so no gathers; kernel._u)
        q[0, lane] = NS[stream, i]
        q[1, lane] = NK[stream, 2, i]
        q[2, lane] = NK[stream, 0, i]
        q[3, lane] = NK[stream, 1, i]
    # then the generator over every lane, its words back into q's rows (each lane's own
    # column: read, then written), then the transform over every lane: two loops, each
    # with its own registers (one loop doing both spills: measured 9.2 against 7.0 ns per
    # lane and pair alone; the same operations, so the same numbers)
    s = np.uint64(stream)
    if pairs & 2:
        for lane in range(nl):
            sample, robot, key, key_hi = q[0, lane], q[1, lane], q[2, lane], q[3, lane]
            q[0, lane], q[1, lane] = _words(key, key_hi, sample, s, np.uint64(0), robot)
            q[2, lane], q[3, lane] = _words(key, key_hi, sample, s, np.uint64(1), robot)
        for lane in range(nl):
            Z[0, lane], Z[1, lane] = _box_muller(q[0, lane], q[1, lane])
            Z[2, lane], Z[3, lane] = _box_muller(q[2, lane], q[3, lane])
    else:
        for lane in range(nl):
            q[0, lane], q[1, lane] = _words(q[2, lane], q[3, lane], q[0, lane], s,
                                            np.uint64(0), q[1, lane])
        for lane in range(nl):
            Z[0, lane], Z[1, lane] = _box_muller(q[0, lane], q[1, lane])


@njit(cache=True, error_model="numpy", fastmath=False)
def normals_rows(keys: np.ndarray, sample: int, stream: int, out: np.ndarray) -> None:
    """Every robot's four normals of one sample, ``out`` (N, 4), for key rows ``keys``
    (N, 3) (:func:`stream_keys`): :func:`normals4` row by row (for a sensor sampled
    outside the tick loop)."""
    for i in range(keys.shape[0]):
        normals4(keys[i, 0], keys[i, 1], sample, stream, keys[i, 2], out[i])


# ----------------------------------------------------------------------------- keys
_MASK64 = (1 << 64) - 1
KEY_BITS = 96
"""Bits of a noise key: Philox4x32's 64-bit key and the counter's word c3."""


def _key_of(seed: Any) -> tuple[int, int]:
    """The 96-bit key of one seed as (its low 64 bits, its high 32 bits): an int below
    2**96 is the key itself; a SeedSequence gives ``generate_state(3, uint32)`` (low word
    first)."""
    if isinstance(seed, np.random.SeedSequence):
        k = [int(v) for v in seed.generate_state(3, np.uint32)]
        return k[0] | (k[1] << 32), k[2]
    s = int(seed)
    if not 0 <= s < 2 ** KEY_BITS:
        raise ValueError(f"a noise seed must be an int in [0, 2**{KEY_BITS}); got {seed!r}")
    return s & _MASK64, s >> 64


def stream_keys(seed: Any, batch: int) -> np.ndarray:
    """Each robot's (key low 64 bits, key high 32 bits, robot word) for a sensor's
    ``seed``, (batch, 3) uint64.

    Parameters
    ----------
    seed : int, SeedSequence, Generator, tuple of int / SeedSequence, or None
        One seed for the batch (every robot the same key, its word its index in the batch;
        a Generator gives a fresh key drawn from it at each call, so it continues), or one
        per robot (robot i's key from ``seed[i]``, word 0: the same as a one-robot run with
        ``seed[i]``); None: no noise (zeros).
    batch : int
        Robots.
    """
    out = np.zeros((batch, 3), dtype=np.uint64)
    if seed is None:
        return out
    if isinstance(seed, tuple):
        a = np.asarray(seed)    # (ints below 2**64: an integer array; else objects)
        if a.ndim == 1 and a.size and a.dtype.kind in "iu" and a.min() >= 0:
            out[:, 0] = a.astype(np.uint64)      # one C loop, no per-robot work
        else:
            out[:, :2] = np.array([_key_of(s) for s in seed], dtype=np.uint64)
        return out
    if isinstance(seed, np.random.Generator):
        k0 = int(seed.integers(0, 2 ** 64, dtype=np.uint64))
        k1 = int(seed.integers(0, 2 ** 32, dtype=np.uint64))
    else:
        k0, k1 = _key_of(seed)
    out[:, 0] = k0
    out[:, 1] = k1
    out[:, 2] = np.arange(batch, dtype=np.uint64)
    return out


compiled_callers(globals(), entries=("normals_rows",))   # (twipkit.sim.engine.jit)
