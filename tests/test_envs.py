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
    lqr.reset(n)
    limit = venv.core.max_command
    lqr_total, lqr_alive = _returns(venv, lambda o: np.clip(
        lqr.step(0.0, o.astype(float), np.zeros((n, 6))) / limit, -1, 1))

    assert lqr_alive.all() and alive.all()            # both balance every start
    # per-step reward is at most 1: the learned policy gets within 5 % of LQR's return
    assert learned.mean() > 0.95 * lqr_total.mean(), (learned.mean(), lqr_total.mean())
    # and a tilt gain of LQR's sign (u = -K x: leaning forward drives the wheels forward)
    assert -lqr.design.K[0, 4] > 0 and mean[4] > 0
