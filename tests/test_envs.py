"""Gymnasium environments (twipkit.envs): conformance, determinism, autoreset, bad input, and
a balancing policy learned from scratch compared with the LQR design."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import twipkit.envs  # noqa: E402, F401  (registers the environments)
from twipkit.config.assembly import build_model  # noqa: E402
from twipkit.control.factory import build_controller  # noqa: E402
from twipkit.envs import TwipVectorEnv  # noqa: E402
from twipkit.envs.core import BALANCE_INITIAL, default_scenario  # noqa: E402
from twipkit.errors import ConfigError  # noqa: E402
from twipkit.sim.scenario import load_scenario  # noqa: E402

SENSED = "examples/muhammad2013_lqr.toml"      # IMU + encoders, 30 N m torque limit


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize(("env_id", "kwargs"), [
    ("twipkit/Balance-v0", {}),
    ("twipkit/Balance-v0", {"scenario": SENSED, "observation": "sensors"}),
    ("twipkit/Drive-v0", {}),
])
def test_check_env(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["status"] == "ok"


def test_sensor_observation_is_the_readings():
    env = gym.make("twipkit/Balance-v0", scenario=SENSED, observation="sensors").unwrapped
    obs, _ = env.reset(seed=1)
    assert env.core.keys == ("accel_forward", "accel_up", "gyro_pitch", "gyro_yaw",
                             "wheel_left", "wheel_right")
    obs, *_ = env.step(np.zeros(2, np.float32))
    readings = env.core.stepper.readings
    # the observation is float32: one rounding, at most half an ulp (2^-24 relative)
    np.testing.assert_allclose(obs, [readings[k][0] for k in env.core.keys], rtol=2.0**-24)
    assert abs(obs[1] - 9.81) < 1.0                     # accel_up reads about g upright


def test_same_seed_same_episodes():
    def run(env_seed):
        env = gym.make("twipkit/Balance-v0").unwrapped
        rng = np.random.default_rng(7)
        obs, _ = env.reset(seed=env_seed)
        out = [obs]
        for _ in range(200):
            obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            out.append(np.append(obs, r))
            if term or trunc:
                obs, _ = env.reset()
                out.append(obs)
        return np.concatenate(out)

    assert np.array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_vector_env_determinism_and_autoreset():
    def run(seed):
        venv = TwipVectorEnv(8, task="balance")
        obs, _ = venv.reset(seed=seed)
        rng = np.random.default_rng(0)
        history = [obs]
        ends = []
        for _ in range(250):                       # 2.5 s: weak random actions -> falls
            obs, rew, term, trunc, _ = venv.step(rng.uniform(-0.05, 0.05, (8, 2)))
            history.append(obs)
            ends.append((rew.copy(), term.copy(), trunc.copy()))
        return np.array(history), ends

    h1, e1 = run(11)
    h2, _ = run(11)
    assert np.array_equal(h1, h2)                 # same seed, same episodes
    terms = np.array([t for _, t, _ in e1])
    assert terms.any()                            # some robots fell ...
    k, i = map(int, np.argwhere(terms)[0])
    rew_next, term_next, _ = e1[k + 1]
    assert rew_next[i] == 0.0 and not term_next[i]          # ... and restarted next step
    obs = h1[k + 2, i]                                       # its first observation
    assert abs(obs[4]) <= BALANCE_INITIAL["phi"] + 1e-6
    assert abs(obs[5]) <= BALANCE_INITIAL["phi_dot"] + 1e-6


LAGGED = """
[scenario]
name = "lagged"
duration = 10.0
seed = 0
substeps = 2
[robot]
preset = "muhammad2013"
[controller]
kind = "lqr"
rate_hz = 100.0
[controller.options]
q = { x = 1.0, psi = 1.0, phi = 100.0 }   # the file's LQR needs weights (actions drive it)
[actuator]
kind = "torque"
torque_limit = 10.0
time_constant = 0.05          # s: a lag of 5 ticks, whose state a reset must clear
[sensors.gyro]
rate_hz = 100.0
bandwidth_hz = 5.0            # Hz: a low-pass of ~3 ticks, whose state too
bias = [0.01, -0.02]          # rad/s: carried by a fresh robot as by a reset one
[sensors.accelerometer]
rate_hz = 100.0
mount_height = 0.1
[sensors.encoders]
counts_per_rev = 1024
"""


def test_a_reset_robot_behaves_like_a_fresh_env(tmp_path):
    """Robot 0 is driven over (full forward command), autoreset, then driven on: from its
    restart it must give exactly the observations and rewards of a fresh single
    environment started in the same state under the same actions, although its actuator
    lag and gyro low-pass were loaded when it fell. (No sensor noise: a fresh robot draws
    its own noise stream; no timed disturbances: they follow the batch's clock.)"""
    from twipkit.envs.core import TwipBatch

    path = tmp_path / "lagged.toml"
    path.write_text(LAGGED, encoding="utf-8")
    venv = TwipVectorEnv(3, scenario=str(path), observation="sensors")
    venv.reset(seed=5)
    rng = np.random.default_rng(1)
    steps = 0
    while True:                                  # push robot 0 over, hold the others up
        actions = np.vstack([[1.0, 1.0], rng.uniform(-0.02, 0.02, (2, 2))])
        _, _, term, trunc, _ = venv.step(actions)
        steps += 1
        assert steps < 300 and not trunc.any()
        if term[0]:
            break
    assert not term[1:].any()
    obs, rew, term, _, _ = venv.step(np.zeros((3, 2)))   # next-step autoreset of robot 0
    assert rew[0] == 0.0 and not term[0]
    x0 = venv.core.stepper.state[0]

    fresh = TwipBatch(load_scenario(path), "balance", 1, observation="sensors")
    fresh.stepper.reset(x0[None])
    first = fresh.observe()
    # bit for bit up to the batch's arithmetic (same engine, same laws): 1e-12 relative
    np.testing.assert_allclose(obs[0], first[0], rtol=1e-12, atol=1e-12)
    for k in range(60):                          # 0.6 s: lag and filter settle 10 times
        a = rng.uniform(-0.3, 0.3, (3, 2))
        obs, rew, term, trunc, _ = venv.step(a)
        f_obs, f_rew, f_term, _ = fresh.step(a[:1])
        np.testing.assert_allclose(obs[0], f_obs[0], rtol=1e-12, atol=1e-12,
                                   err_msg=f"step {k} after the restart")
        assert rew[0] == pytest.approx(f_rew[0], rel=1e-12, abs=1e-12)
        assert term[0] == f_term[0]
        if term[0]:
            break


def test_vector_env_spaces():
    venv = TwipVectorEnv(4, task="drive")
    obs, _ = venv.reset(seed=0)
    assert venv.observation_space.contains(obs) and obs.shape == (4, 9)
    assert venv.action_space.shape == (4, 2)
    obs, rew, term, trunc, _ = venv.step(venv.action_space.sample())
    assert obs.shape == (4, 9) and rew.shape == term.shape == trunc.shape == (4,)


def test_bad_input():
    with pytest.raises(ConfigError, match=r"observation must be one of \['state', 'sensors'\]"):
        gym.make("twipkit/Balance-v0", observation="pixels")
    env = gym.make("twipkit/Balance-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"action must have shape \(2,\).*got shape \(3,\)"):
        env.step(np.zeros(3, np.float32))
    venv = TwipVectorEnv(3)
    venv.reset(seed=0)
    with pytest.raises(ConfigError, match=r"action must have shape \(3, 2\)"):
        venv.step(np.zeros((2, 2)))
    with pytest.raises(ConfigError, match=r"action must be finite numbers in \[-1, 1\]"):
        venv.step(np.array([[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]]))
    with pytest.raises(ConfigError, match=r"action must be finite numbers"):
        env.step(np.array([np.inf, 0.0], np.float32))
    with pytest.raises(ConfigError, match="needs \\[sensors"):
        gym.make("twipkit/Balance-v0", observation="sensors")
    with pytest.raises(ConfigError, match="needs a \\[course\\]"):
        gym.make("twipkit/Drive-v0", scenario=str(default_scenario("balance")))


# ------------------------------------------------------------------ learnability
HORIZON = 300        # steps (3 s at 100 Hz): long enough to fall without control


def _returns(venv, policy):
    """Undiscounted return of each robot's first episode over HORIZON steps."""
    obs, _ = venv.reset(seed=123)
    total = np.zeros(venv.num_envs)
    alive = np.ones(venv.num_envs, dtype=bool)
    for _ in range(HORIZON):
        obs, rew, term, trunc, _ = venv.step(policy(obs))
        total += np.where(alive, rew, 0.0)
        alive &= ~(term | trunc)
    return total, alive


def test_cross_entropy_learns_to_balance_about_as_well_as_lqr():
    """Cross-entropy search over a linear policy a = clip(obs . w) (both wheels alike).

    From zero knowledge (mean 0, std 1 in action units per state unit), 64 candidates per
    generation, each one robot of the vector environment, the 10 best refit the Gaussian.
    """
    n = 64
    venv = TwipVectorEnv(n, task="balance")
    rng = np.random.default_rng(0)
    mean, std = np.zeros(6), np.ones(6)
    for _ in range(10):
        w = mean + std * rng.standard_normal((n, 6))
        total, _ = _returns(venv, lambda o, w=w: np.repeat(
            np.clip(np.sum(o * w, axis=1), -1, 1)[:, None], 2, axis=1))
        elite = w[np.argsort(total)[-10:]]
        mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.02
    learned, alive = _returns(venv, lambda o: np.repeat(
        np.clip(o @ mean, -1, 1)[:, None], 2, axis=1))

    # the LQR design of the same scenario, its law run by twipkit's controller object
    spec = load_scenario(default_scenario("balance"))
    model = build_model(spec)
    lqr = build_controller(model, {**spec.controller["options"], "kind": "lqr"}, spec.dt)
    from twipkit.sim.engine import ControllerSteps

    steps = ControllerSteps(lqr, batch=n)     # the engine's compiled law of the design
    limit = venv.core.max_command
    lqr_total, lqr_alive = _returns(venv, lambda o: np.clip(
        steps.step(0.0, o.astype(float), np.zeros((n, 6))) / limit, -1, 1))

    assert lqr_alive.all() and alive.all()            # both balance every start
    # per-step reward is at most 1: the learned policy gets within 5 % of LQR's return
    assert learned.mean() > 0.95 * lqr_total.mean(), (learned.mean(), lqr_total.mean())
    # and a tilt gain of LQR's sign (u = -K x: leaning forward drives the wheels forward)
    assert -lqr.design.K[0, 4] > 0 and mean[4] > 0


def test_vector_env_passes_check_env_s_checks():
    """Gymnasium 1.x's check_env takes single environments only; the same checks, made on
    the vector environment: spaces and dtypes, reset and step determinism under a seed,
    a fresh observation array every call, reset options accepted, autoreset mode."""
    from gymnasium.utils.env_checker import data_equivalence
    from gymnasium.vector import AutoresetMode

    venv = TwipVectorEnv(5, task="drive")
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs1, info = venv.reset(seed=123)
    assert isinstance(info, dict) and venv.observation_space.contains(obs1)
    assert obs1.dtype == np.float32 and obs1.shape == (5, venv.single_observation_space.shape[0])
    obs2, _ = venv.reset(seed=123)
    assert data_equivalence(obs1, obs2, exact=True)             # check_reset_seed_determinism
    obs3, _ = venv.reset()
    assert not data_equivalence(obs1, obs3)                     # ... the draws moved on
    venv.reset(seed=7, options={})                              # check_reset_options
    actions = np.random.default_rng(0).uniform(-1, 1, (20, 5, 2)).astype(np.float32)

    def run():
        venv.reset(seed=9)
        out = []
        for a in actions:
            out.append(venv.step(a))
        return out

    first, second = run(), run()
    for s1, s2 in zip(first, second):                           # check_step_determinism
        for part1, part2 in zip(s1[:4], s2[:4]):
            assert data_equivalence(part1, part2, exact=True)
    obs, rew, term, trunc, info = first[0]
    assert venv.observation_space.contains(obs)
    assert rew.dtype == np.float64 and term.dtype == trunc.dtype == bool
    assert rew.shape == term.shape == trunc.shape == (5,) and isinstance(info, dict)
    # check_returned_data_not_reused: no two calls hand out the same buffer
    assert not np.shares_memory(first[0][0], first[1][0])
    assert not np.shares_memory(obs1, obs2)
