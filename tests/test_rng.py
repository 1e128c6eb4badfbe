"""The compiled sensor noise generator (twipkit.sim.engine.rng): Philox4x64-10 against
Random123's published known-answer vectors and numpy's Philox bit generator; its normals
against the normal distribution; independence across keys, robots and streams; and the
stream contract in simulations (the same file repeats bit for bit, a robot's noise does not
depend on its batch)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from scipy import stats

from twipkit.sim.engine import rng

U = np.uint64
MASK = 2 ** 64 - 1

# Random123's kat_vectors file (Salmon et al. 2011), "philox4x64 10" lines: counter (4
# words), key (2 words), the four output words
KAT = [
    ((0, 0, 0, 0), (0, 0),
     (0x16554d9eca36314c, 0xdb20fe9d672d0fdc, 0xd7e772cee186176b, 0x7e68b68aec7ba23b)),
    ((MASK,) * 4, (MASK,) * 2,
     (0x87b092c3013fe90b, 0x438c3c67be8d0224, 0x9cc7d7c69cd777b6, 0xa09caebf594f0ba0)),
    ((0x243f6a8885a308d3, 0x13198a2e03707344, 0xa4093822299f31d0, 0x082efa98ec4e6c89),
     (0x452821e638d01377, 0xbe5466cf34e90c6c),
     (0xa528f45403e61d95, 0x38c72dbd566e9788, 0xa5a1610e72fd18b5, 0x57bd43b5e52b7fe6)),
]

# one check's false-alarm probability: 1e-5 (two-sided normal quantile 4.42); the file makes
# about 15 checks, so a correct generator fails it with probability ~1.5e-4 (the keys are
# fixed: the outcome is deterministic, this is the a-priori chance a good one would fail)
ALPHA = 1e-5
Z = stats.norm.isf(ALPHA / 2)


@pytest.mark.parametrize(("counter", "key", "words"), KAT)
def test_philox_known_answers(counter, key, words):
    got = rng.philox4x64(*map(U, counter), *map(U, key))
    assert [int(w) for w in got] == list(words)


def test_philox_equals_numpys_bit_generator():
    """numpy's Philox is Philox4x64-10 too; it increments its 256-bit counter before each
    block, so a generator started at c - 1 gives the block at c. Random counters and keys,
    with carries across words."""
    g = np.random.default_rng(0)
    for _ in range(50):
        c = [int(v) for v in g.integers(0, 2 ** 64, size=4, dtype=np.uint64)]
        k = [int(v) for v in g.integers(0, 2 ** 64, size=2, dtype=np.uint64)]
        c[0] = [0, 1, MASK, c[0]][int(g.integers(4))]
        value = c[0] + (c[1] << 64) + (c[2] << 128) + (c[3] << 192)
        ref = np.random.Philox(counter=(value - 1) % 2 ** 256, key=k[0] + (k[1] << 64))
        got = rng.philox4x64(*map(U, c), *map(U, k))
        assert [int(w) for w in got] == [int(w) for w in ref.random_raw(4)]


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
    """The transform of the module docstring, written out on the words."""
    z = _normals(n=3, start=5)
    for j in range(3):
        w = [int(v) for v in rng.philox4x64(U(5 + j), U(1), U(0), U(0), U(7), U(0))]
        want = []
        for a, b in ((w[0], w[1]), (w[2], w[3])):
            u1 = ((a >> 11) + 1) * 2.0 ** -53
            u2 = (b >> 11) * 2.0 ** -53
            r = math.sqrt(-2.0 * math.log(u1))
            want += [r * math.cos(2 * math.pi * u2), r * math.sin(2 * math.pi * u2)]
        np.testing.assert_allclose(z[j], want, rtol=1e-15, atol=1e-15)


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
    """An int seed is the key (low word first); a SeedSequence its generate_state; one seed
    for the batch gives every robot its index as its word; per-robot seeds word 0."""
    k = rng.stream_keys(5, 3)
    assert k.dtype == np.uint64 and k.tolist() == [[5, 0, 0], [5, 0, 1], [5, 0, 2]]
    big = 3 + (9 << 64)
    assert rng.stream_keys(big, 1).tolist() == [[3, 9, 0]]
    per = rng.stream_keys((4, 2 ** 64 - 1), 2)
    assert per.tolist() == [[4, 0, 0], [2 ** 64 - 1, 0, 0]]
    ss = np.random.SeedSequence(11)
    want = [int(v) for v in ss.generate_state(2, np.uint64)]
    assert rng.stream_keys(ss, 2)[:, :2].tolist() == [want, want]
    assert rng.stream_keys((ss, 4), 2).tolist() == [[*want, 0], [4, 0, 0]]
    g = np.random.default_rng(1)
    first, second = rng.stream_keys(g, 1), rng.stream_keys(g, 1)
    assert first.tolist() != second.tolist()          # a Generator continues
    with pytest.raises(ValueError, match="2\\*\\*128"):
        rng.stream_keys(2 ** 128, 1)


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
