"""The compiled sensor noise generator (twipkit.sim.engine.rng): Philox4x32-10 against
Random123's published known-answer vectors and a plain-Python transcription of the
published round function (tests/engine_oracles.philox4x32_10); its normals against the
normal distribution; independence across keys, robots and streams; and the stream contract
in simulations (the same file repeats bit for bit, a robot's noise does not depend on its
batch)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from scipy import stats

from tests.engine_oracles import philox4x32_10
from twipkit.sim.engine import rng

U = np.uint64
MASK = 2 ** 32 - 1

# Random123's kat_vectors file (Salmon et al. 2011), "philox4x32 10" lines: counter (4
# words), key (2 words), the four output words
KAT = [
    ((0, 0, 0, 0), (0, 0), (0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8)),
    ((MASK,) * 4, (MASK,) * 2, (0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd)),
    ((0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344), (0xa4093822, 0x299f31d0),
     (0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1)),
]

# one check's false-alarm probability: 1e-5 (two-sided normal quantile 4.42); the file makes
# about 15 checks, so a correct generator fails it with probability ~1.5e-4 (the keys are
# fixed: the outcome is deterministic, this is the a-priori chance a good one would fail)
ALPHA = 1e-5
Z = stats.norm.isf(ALPHA / 2)


@pytest.mark.parametrize(("counter", "key", "words"), KAT)
def test_philox_known_answers(counter, key, words):
    got = rng.philox4x32(*map(U, counter), *map(U, key))
    assert [int(w) for w in got] == list(words)
    assert philox4x32_10(counter, key) == list(words)       # the oracle too


def test_philox_equals_the_plain_python_transcription():
    """The compiled rounds (32-bit words held in uint64) against the published round
    function in Python ints, on random counters and keys and the words' extremes."""
    g = np.random.default_rng(0)
    for _ in range(200):
        c = [int(v) for v in g.integers(0, 2 ** 32, size=4, dtype=np.uint64)]
        k = [int(v) for v in g.integers(0, 2 ** 32, size=2, dtype=np.uint64)]
        c[0] = [0, 1, MASK, c[0]][int(g.integers(4))]
        got = rng.philox4x32(*map(U, c), *map(U, k))
        assert [int(w) for w in got] == philox4x32_10(c, k)


@njit(cache=False)
def _table(k0, k1, stream, robot, start, n):
    """n blocks of four normals, samples start .. start+n-1, (n, 4)."""
    out = np.empty((n, 4))
    z = np.empty(4)
    for j in range(n):
        rng.normals4(k0, k1, start + j, stream, robot, z)
        out[j] = z
    return out


def _normals(k0=7, k1=0, stream=1, robot=0, start=0, n=25_000):
    return _table(U(k0), U(k1), stream, U(robot), start, n)


def test_normals_are_box_muller_of_the_words():
    """The counter and the transform of the module docstring, written out on the words:
    sample k's pair j is the call at counter (k, stream * 2 + j, robot, key high word)
    under the key's low 64 bits, its words joined into two 64-bit ones."""
    z = _normals(n=3, start=5, k0=7 + (3 << 32), k1=9, robot=2)
    for j in range(3):
        want = []
        for pair in (0, 1):
            w = philox4x32_10((5 + j, 1 * 2 + pair, 2, 9), (7, 3))
            a, b = w[0] | (w[1] << 32), w[2] | (w[3] << 32)
            u1 = ((a >> 11) + 1) * 2.0 ** -53
            u2 = (b >> 11) * 2.0 ** -53
            r = math.sqrt(-2.0 * math.log(u1))
            want += [r * math.cos(2 * math.pi * u2), r * math.sin(2 * math.pi * u2)]
        np.testing.assert_allclose(z[j], want, rtol=1e-15, atol=1e-15)
    # a sample index past 2**32 carries into the second word (no wrap onto sample 0)
    far = _normals(n=1, start=2 ** 32 + 5, k0=7 + (3 << 32), k1=9, robot=2)
    assert not np.any(far[0] == z[0])
    w = philox4x32_10((5, (1 << 3) + 1 * 2, 2, 9), (7, 3))
    a, b = w[0] | (w[1] << 32), w[2] | (w[3] << 32)
    r = math.sqrt(-2.0 * math.log(((a >> 11) + 1) * 2.0 ** -53))
    assert far[0, 0] == pytest.approx(r * math.cos(2 * math.pi * (b >> 11) * 2.0 ** -53),
                                      rel=1e-15)


def test_normals_have_the_normal_distribution():
    """1e5 draws: mean 0 and variance 1 within the ALPHA bounds (std 1/sqrt(n) and
    sqrt(2/n)), each of the four positions of a block as well as all together, and a
    Kolmogorov-Smirnov test against N(0, 1) at p > ALPHA."""
    z = _normals()
    x = z.ravel()
    n = x.size
    assert n == 100_000
    assert abs(x.mean()) < Z / math.sqrt(n)
    assert abs(x.var() - 1.0) < Z * math.sqrt(2.0 / n)
    assert stats.kstest(x, "norm").pvalue > ALPHA
    for j in range(4):
        m = z[:, j].size
        assert abs(z[:, j].mean()) < Z / math.sqrt(m), j
        assert abs(z[:, j].var() - 1.0) < Z * math.sqrt(2.0 / m), j
    # the tails: |z| > 3 has probability 0.0027; binomial bound
    p = 2 * stats.norm.sf(3.0)
    tail = np.mean(np.abs(x) > 3.0)
    assert abs(tail - p) < Z * math.sqrt(p * (1 - p) / n)


@pytest.mark.parametrize("other", [
    dict(robot=1), dict(stream=2), dict(k0=8), dict(k1=1), dict(start=1),
])
def test_streams_are_uncorrelated(other):
    """Neighbouring robots' words, streams, keys and the next sample: correlation within
    the ALPHA bound of zero (std 1/sqrt(n)) at every position of the block; and the
    positions within a block among themselves."""
    a = _normals()
    b = _normals(**other)
    n = a.shape[0]
    for j in range(4):
        r = np.corrcoef(a[:, j], b[:, j])[0, 1]
        assert abs(r) < Z / math.sqrt(n), (other, j, r)
    # different streams are different numbers altogether
    assert not np.any(a == b)


def test_positions_within_a_block_are_uncorrelated():
    z = _normals()
    n = z.shape[0]
    c = np.corrcoef(z.T)
    off = c[~np.eye(4, dtype=bool)]
    assert np.all(np.abs(off) < Z / math.sqrt(n))
    # and squares (Box-Muller pairs share a radius: z0^2 + z1^2 is exponential, but z0^2
    # and z1^2 are independent chi-square(1) variables)
    s = np.corrcoef((z ** 2).T)
    assert abs(s[0, 1]) < Z / math.sqrt(n) and abs(s[2, 3]) < Z / math.sqrt(n)


def test_stream_keys():
    """An int seed is the 96-bit key (its low 64 bits, then its high 32); a SeedSequence
    its generate_state(3, uint32); one seed for the batch gives every robot its index as
    its word; per-robot seeds word 0."""
    k = rng.stream_keys(5, 3)
    assert k.dtype == np.uint64 and k.tolist() == [[5, 0, 0], [5, 0, 1], [5, 0, 2]]
    big = 3 + (9 << 64)
    assert rng.stream_keys(big, 1).tolist() == [[3, 9, 0]]
    per = rng.stream_keys((4, 2 ** 64 - 1), 2)
    assert per.tolist() == [[4, 0, 0], [2 ** 64 - 1, 0, 0]]
    ss = np.random.SeedSequence(11)
    w = [int(v) for v in ss.generate_state(3, np.uint32)]
    want = [w[0] | (w[1] << 32), w[2]]
    assert rng.stream_keys(ss, 2)[:, :2].tolist() == [want, want]
    assert rng.stream_keys((ss, 4), 2).tolist() == [[*want, 0], [4, 0, 0]]
    g = np.random.default_rng(1)
    first, second = rng.stream_keys(g, 1), rng.stream_keys(g, 1)
    assert first.tolist() != second.tolist()          # a Generator continues
    assert first[0, 1] < 2 ** 32 and second[0, 1] < 2 ** 32
    assert rng.stream_keys(2 ** 96 - 1, 1).tolist() == [[2 ** 64 - 1, 2 ** 32 - 1, 0]]
    with pytest.raises(ValueError, match="2\\*\\*96"):
        rng.stream_keys(2 ** 96, 1)


# ------------------------------------------------------------------ the contract in runs
def _noisy_run(seeds, x0, duration=0.3):
    from twipkit.control.factory import build_controller, build_estimator
    from twipkit.model import load_model
    from twipkit.sim.engine import simulate
    from twipkit.sim.sensors import Accelerometer, Gyro, TiltSensor, WheelEncoders

    model = load_model("muhammad2013")
    dt = 0.005
    sensors = [Gyro(rate_hz=None, noise_std=0.01, bias_random_walk=0.01, seed=seeds),
               Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.05, seed=seeds),
               TiltSensor(rate_hz=100.0, resolution=1e-3, seed=seeds),
               WheelEncoders(rate_hz=None, counts_per_rev=1024)]
    est = build_estimator(model, {"kind": "complementary", "a": 0.98}, dt,
                          tuple(k for s in sensors for k in s.keys))
    ctrl = build_controller(model, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0,
                                                         "psi": 1.0}}, dt)
    return simulate(model, ctrl, duration=duration, x0=x0, sensors=sensors, estimator=est)


def test_one_seed_for_the_batch_robot_i_depends_on_its_index_only():
    """With one int seed for a batch, robot i's readings are those of robot i of any
    larger batch (its counter word is its index), bit for bit, and robots differ."""
    x0 = np.zeros((5, 6))
    x0[:, 4] = 0.05
    small = _noisy_run(3, x0[:2])
    large = _noisy_run(3, x0)
    for key in small.measurements:
        np.testing.assert_array_equal(small.measurements[key], large.measurements[key][:2])
    assert not np.array_equal(large.measurements["gyro_pitch"][0],
                              large.measurements["gyro_pitch"][1])


def test_per_robot_seeds_and_a_lone_robot_agree_bit_for_bit():
    """A robot keyed by seed s reads the same alone (seed=s), or as any row of a batch of
    per-robot seeds, and the same file repeats bit for bit."""
    x0 = np.zeros((3, 6))
    x0[:, 4] = 0.05
    batch = _noisy_run([21, 22, 23], x0)
    again = _noisy_run([21, 22, 23], x0)
    alone = _noisy_run(22, x0[1])
    for key in batch.measurements:
        np.testing.assert_array_equal(batch.measurements[key], again.measurements[key])
        np.testing.assert_array_equal(batch.measurements[key][1], alone.measurements[key][0])
    np.testing.assert_array_equal(batch.states[1], alone.states[0])
