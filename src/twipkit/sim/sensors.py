"""Sensors: accelerometer, gyro, tilt sensor (inclinometer), wheel encoders.

Each sensor has its own sample rate and its own random stream, and produces the measurement
keys of docs/internal-contracts.md ("Measurements"), each an array of shape (N,)::

    Accelerometer   accel_forward, accel_up   m/s^2   specific force in body axes
    Gyro            gyro_pitch, gyro_yaw      rad/s   body rates (band-limited; noise, bias,
                                                      bias drift, resolution)
    TiltSensor      tilt                      rad     inclinometer (Lee, Kim and Kwak (KAIST))
    WheelEncoders   wheel_left, wheel_right   rad     quantised angle relative to the body

A sensor samples at the first controller tick at or after each of its due times (so a 100 Hz
sensor under a 1 kHz controller is read every 10th tick, its value held in between). ``rate_hz
= None`` samples at every tick. A sensor faster than the controller (a 1 kHz IMU under a 200 Hz
loop) samples at the RK4 substep boundaries between ticks (the first at or after each due
time; the compiled engine, :mod:`twipkit.sim.engine.laws`), and its ``readout`` says what the
controller's tick gets:

* ``"latest"`` (default; decimation): the latest sample, the one at the tick itself when one
  is due then;
* ``"mean"`` (averaging, as a firmware that accumulates samples in an interrupt does): the
  mean of the samples taken since the previous tick, the one at this tick included, i.e.
  over ``(t_{k-1}, t_k]`` (the first tick: the sample at ``t = 0``).

The readout does not change what is sampled, nor the random stream; for a sensor no faster
than the controller it makes no difference (one sample per tick at most).

Noise
-----
White noise is given either as a standard deviation per sample (``noise_std``) or as a
density (``noise_density``, unit/sqrt(Hz)); a density ``n`` sampled at ``f`` Hz has
``std = n sqrt(f)`` (the IMU data-sheet convention, e.g. Kalibr's ``sigma_d = sigma /
sqrt(dt)``). A bias random walk of ``b`` (unit/sqrt(s)) adds ``b sqrt(dt)`` standard normal
steps per sample, so the bias variance grows as ``b^2 t``.

Random streams
--------------
The engine computes each noisy sensor's standard normals where the sensor samples, inside
the compiled loop, from a counter-based generator (:mod:`twipkit.sim.engine.rng`):
Philox4x32-10 (Salmon et al. 2011, the Random123 generator; cuRAND's default Philox) of a
96-bit key and the counter (sample index, stream and pair, robot word, the key's high 32
bits), each call's four 32-bit words turned into a pair of normals by the Box-Muller
transform (53-bit uniforms). The stream is the sensor kind (accelerometer 0, gyro 1, tilt
sensor 2), so two sensors with the same seed still have independent noise. Nothing is
drawn ahead or held in Python. Every noisy sensor takes a ``seed`` in one of two forms:

* **one seed for the batch** -- an int (below 2**96: the key itself), a
  :class:`numpy.random.SeedSequence` (the key its ``generate_state(3, uint32)``) or a
  :class:`numpy.random.Generator` (a key drawn from it each run, so it continues). Robot i's
  counter carries its index i in the batch: robots get independent noise, and robot i's
  values depend on its index only, not on the batch size.
* **one seed per robot** -- a sequence of N ints and/or SeedSequences (not Generators), N
  the batch size at :meth:`Sensor.reset`. Robot i is keyed by ``seed[i]`` with robot word
  0: exactly a one-robot run with ``seed=seed[i]``. So robot i's readings are identical
  whatever batch it runs in -- alone, or as row k of a batch of any size.

A sensor's k-th sample (k = 0, 1, ...) takes the four normals of sample index k (two
pairs, one generator call each): an accelerometer uses the first two (forward, up), a gyro
the first two for its bias walk (from its second sample on) and the last two for its noise
(pitch, yaw), a tilt sensor the first. The same file therefore gives the same noise bit
for bit, on every run and in any batch. A restarted robot (``Stepper.reset_robots``)
re-samples with its latest sample's normals and then runs on in its stream.

The noise settings (``noise_std``, ``noise_density``, ``resolution``) are one number or one
per robot (a sequence of N); a robot whose setting is zero gets no noise.

The classes here describe the sensors (validated settings, seeds, :meth:`Sensor.describe`);
their laws run compiled (:mod:`twipkit.sim.engine.laws`) in the engine's tick loop. To read
sensors outside :func:`~twipkit.sim.engine.simulate` (a test, a state history of one's own),
:class:`twipkit.sim.engine.offline.SensorSteps` samples them at given times and states with
the same laws and the same noise; a sensor faster than the controller needs the states at
the substep boundaries between ticks there too (its ``substep_states``), as it samples
there inside the engine.

Geometry
--------
Axes (DESIGN.md): the heading frame (forward e_f, left e_l, up e_u) lies on the ground
plane; the body's forward axis is ``cos(phi) e_f - sin(phi) e_u`` and its up axis
``sin(phi) e_f + cos(phi) e_u``. On a slope ``alpha`` (uphill along world +X; the model's
``phi`` is measured from the ground normal) gravity in the heading frame is
``-g cos(alpha) e_u - g sin(alpha) (cos(psi) e_f - sin(psi) e_l)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.model.plant import Plant
from twipkit.validation import check_number

__all__ = ["READOUTS", "Accelerometer", "Gyro", "Sensor", "SensorSuite", "TiltSensor",
           "WheelEncoders", "geometry_from_params", "white_noise_std"]

SeedLike = int | np.random.SeedSequence | np.random.Generator
RobotSeed = int | np.random.SeedSequence
SeedsLike = SeedLike | Sequence[RobotSeed]
Level = float | Sequence[float] | np.ndarray
"""A noise setting: one number for the batch or one per robot."""

READOUTS = ("latest", "mean")
"""What a sensor faster than the controller gives at a tick (module docstring)."""

def _pair(value: Any, what: str) -> np.ndarray:
    """A number or two numbers, as a (2,) array."""
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != 2:
            raise ConfigError(f"{what} must be one number or two; got {value!r}")
        return np.array([check_number(v, what) for v in value])
    number = check_number(value, what)
    return np.array([number, number])


def _robot_seed(seed: Any) -> RobotSeed | None:
    """An int (>= 0) or SeedSequence as it is stored; None if it is neither."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and \
            0 <= seed < 2 ** 96:      # (a noise key has 96 bits: twipkit.sim.engine.rng)
        return int(seed)
    return None


def _int_seeds(seeds: Any) -> tuple[int, ...] | None:
    """Per-robot seeds that are all Python ints (or an integer array) in [0, 2**64), as a
    tuple of ints, checked in one numpy pass (a batch's seeds: one Python check per robot
    cost about 0.4 ms per thousand robots at each run); None for anything else (the caller
    checks it seed by seed: bools, SeedSequences, larger ints)."""
    if isinstance(seeds, np.ndarray):
        a = seeds
    elif set(map(type, seeds)) == {int}:
        a = np.asarray(seeds)       # (an int above 2**64: an object array)
    else:
        return None
    if a.ndim != 1 or a.size == 0 or a.dtype.kind not in "iu" or a.min() < 0:
        return None
    return tuple(a.tolist())


def _seed(seed: Any, what: str) -> SeedLike | tuple[RobotSeed, ...]:
    """One seed for the batch, or a tuple of per-robot seeds (module docstring)."""
    if isinstance(seed, np.random.Generator):
        return seed
    single = _robot_seed(seed)
    if single is not None:
        return single
    if isinstance(seed, (list, tuple, np.ndarray)) and not (
            isinstance(seed, np.ndarray) and seed.ndim != 1):
        ints = _int_seeds(seed)
        if ints is not None:
            return ints
        seeds = [_robot_seed(s) for s in seed]
        bad = [i for i, s in enumerate(seeds) if s is None]
        if seeds and not bad:
            return tuple(seeds)  # type: ignore[arg-type]
        if bad:
            raise ConfigError(f"{what} per-robot seeds must be ints in [0, 2**96) or numpy "
                              f"SeedSequences; seed[{bad[0]}] is {seed[bad[0]]!r}")
        raise ConfigError(f"{what} per-robot seeds must be a non-empty sequence; got "
                          f"{seed!r}")
    raise ConfigError(f"{what} seed must be an int in [0, 2**96), a numpy SeedSequence, a "
                      f"Generator, or a sequence of per-robot ints / SeedSequences; got "
                      f"{seed!r}")


def _level(value: Any, what: str) -> float | np.ndarray | None:
    """A non-negative noise setting: None, one number, or one per robot ((N,) array)."""
    if value is None:
        return None
    if isinstance(value, (list, tuple, np.ndarray)):
        values = np.asarray(value)
        if values.ndim != 1 or values.size == 0:
            raise ConfigError(f"{what} must be one number or a non-empty list of one per "
                              f"robot; got {value!r}")
        return np.array([check_number(v, what, non_negative=True) for v in values])
    return check_number(value, what, non_negative=True)


def _any(value: float | np.ndarray | None) -> bool:
    """True if a noise setting is non-zero for some robot."""
    return value is not None and bool(np.any(np.asarray(value) != 0.0))


def _per_robot(value: float | np.ndarray, batch: int, what: str) -> float | np.ndarray:
    """Check a per-robot setting's length against the batch (a number passes)."""
    if isinstance(value, np.ndarray) and value.shape != (batch,):
        raise ConfigError(f"{what} has {value.size} per-robot values but the batch has "
                          f"{batch} robots; give one number or one per robot")
    return value


def white_noise_std(*, noise_std: Level | None, noise_density: Level | None,
                    rate_hz: float, what: str) -> float | np.ndarray:
    """Standard deviation per sample of white noise given as a std or a density.

    Parameters
    ----------
    noise_std : float, sequence of float or None
        Per-sample standard deviation (sensor unit), one or one per robot.
    noise_density : float, sequence of float or None
        Density, sensor unit / sqrt(Hz), one or one per robot; ``std = noise_density *
        sqrt(rate_hz)``.
    rate_hz : float
        Sample rate, Hz.
    what : str
        Name for error messages.

    Returns
    -------
    float or numpy.ndarray (N,)
        A number if the setting is one number, else one per robot.
    """
    if noise_std is not None and noise_density is not None:
        raise ConfigError(f"{what}: give noise_std or noise_density, not both; got "
                          f"noise_std={noise_std!r}, noise_density={noise_density!r}")
    if noise_std is not None:
        return _level(noise_std, f"{what} noise_std")  # type: ignore[return-value]
    if noise_density is not None:
        return _level(noise_density, f"{what} noise_density") * math.sqrt(  # type: ignore
            rate_hz)
    return 0.0


def geometry_from_params(model: Plant | None, params: np.ndarray | None, batch: int
                         ) -> dict[str, np.ndarray]:
    """Per-robot geometry the sensors need, each (N,): gravity, wheel_radius, half_track,
    slope (m/s^2, m, m, rad). Empty for a model without physical parameters."""
    from twipkit.params import PARAM_NAMES

    if params is None:
        if model is None or getattr(model, "params", None) is None:
            return {}
        params = model.param_vector()
    p = np.broadcast_to(np.asarray(params, dtype=float), (batch, len(PARAM_NAMES)))
    index = {name: i for i, name in enumerate(PARAM_NAMES)}
    return {"gravity": p[:, index["gravity"]].copy(),
            "wheel_radius": p[:, index["wheel_radius"]].copy(),
            "half_track": p[:, index["half_track"]].copy(),
            "slope": p[:, index["slope"]].copy()}


def _needs(geometry: Mapping[str, np.ndarray], key: str, sensor: str, remedy: str
           ) -> np.ndarray:
    if key not in geometry:
        raise ConfigError(f"the {sensor} needs the robot's {key}, but the model has no "
                          f"physical parameters (a published linear model); {remedy}")
    return geometry[key]


class Sensor:
    """Base class: sample rate, random stream, readout (the law is the engine's).

    Subclasses set :attr:`keys` and their settings.

    Attributes
    ----------
    name : str
        Name of the sensor (``"accelerometer"``, ...).
    keys : tuple of str
        Measurement keys produced.
    needs_derivative : bool
        True if the law needs the state derivative (accelerations).
    """

    name: str = "sensor"
    keys: tuple[str, ...] = ()
    needs_derivative: bool = False

    def __init__(self, *, rate_hz: float | None, seed: SeedsLike | None = None,
                 readout: str = "latest") -> None:
        self.rate_hz = None if rate_hz is None else check_number(rate_hz, f"{self.name} rate_hz",
                                                            positive=True)
        if readout not in READOUTS:
            raise ConfigError(f"{self.name} readout must be one of {list(READOUTS)}; got "
                              f"{readout!r}")
        self.readout = readout
        self.seed = None if seed is None else _seed(seed, self.name)
        self.batch = 0
        self.period = 0.0

    def reset(self, batch: int, *, dt: float, geometry: Mapping[str, np.ndarray]) -> None:
        """Check and settle the settings for ``batch`` robots under a controller of period
        ``dt`` s (the sample period, the per-robot noise levels, the geometry): what the
        engine's set-up reads (:mod:`twipkit.sim.engine.run`).

        Raises
        ------
        ConfigError
            If its per-robot seeds or settings do not number ``batch``, or the robot lacks
            the geometry it needs.
        """
        self.batch = int(batch)
        self.period = dt if self.rate_hz is None else 1.0 / self.rate_hz
        if isinstance(self.seed, tuple) and len(self.seed) != self.batch:
            raise ConfigError(f"{self.name} has {len(self.seed)} per-robot seeds but the "
                              f"batch has {self.batch} robots; give one seed per robot "
                              "or one int for the batch")
        self._geometry = dict(geometry)
        self._reset_state()

    @property
    def per_robot_seeds(self) -> bool:
        """True if every robot has its own random stream (module docstring)."""
        return isinstance(self.seed, tuple)

    def _reset_state(self) -> None:
        """Subclass hook: clear internal state after :meth:`reset`."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        out: dict[str, Any] = {"name": self.name, "rate_hz": self.rate_hz}
        if self.readout != "latest":
            out["readout"] = self.readout
        return out


def _jsonable(value: float | np.ndarray | None) -> float | list[float] | None:
    return value.tolist() if isinstance(value, np.ndarray) else value


class Accelerometer(Sensor):
    """Two-axis accelerometer on the body, ``mount_height`` above the axle.

    Reads the specific force (acceleration of the sensor point minus gravity) along the
    body's forward and up axes: upright at rest ``(0, +g)``; tilted forward by phi at rest
    ``(-g sin phi, g cos phi)``. The body's own linear, tangential (``h phi''``) and
    centripetal (``h phi_dot^2``) acceleration is included, which is why a tilt taken from it
    alone is corrupted whenever the robot accelerates (the Arduino adaptive-PD paper, section 3.1).

    The sensor point is ``O + h (sin phi e_f + cos phi e_u)`` (``h = mount_height``) with the
    axle midpoint O moving at v along e_f and the frame turning at psi_dot; differentiating
    twice, its acceleration in the heading frame (forward, up) is::

        a_f = v' + h (phi'' cos phi - (phi_dot^2 + psi_dot^2) sin phi)
        a_u = -h (phi'' sin phi + phi_dot^2 cos phi)

    and the reading is ``f = a - g_vec`` (gravity as in the module docstring) along the
    body axes, ``(f_f cos phi - f_u sin phi, f_f sin phi + f_u cos phi)``, plus bias and
    noise, clipped to the range.

    Parameters
    ----------
    rate_hz : float or None
        Sample rate, Hz (None: every controller tick).
    mount_height : float
        Distance of the sensor from the axle along the body's up axis, m (>= 0).
    noise_std, noise_density : float or sequence of float, optional
        White noise per axis: m/s^2 per sample, or m/s^2/sqrt(Hz) (module docstring); one
        value, or one per robot.
    bias : float or (float, float)
        Constant bias (forward, up), m/s^2.
    range : float, optional
        Saturation of each axis, +/- m/s^2 (e.g. 2 g = 19.6); None for none.
    seed : int, SeedSequence, Generator or sequence of int / SeedSequence, optional
        Random stream of the noise for the batch, or one per robot (module docstring);
        required when there is noise.
    readout : {"latest", "mean"}
        Faster than the controller: the latest sample, or the mean of those since the last
        tick (module docstring).
    """

    name = "accelerometer"
    keys = ("accel_forward", "accel_up")
    needs_derivative = True

    def __init__(self, *, rate_hz: float | None, mount_height: float,
                 noise_std: Level | None = None, noise_density: Level | None = None,
                 bias: float | Sequence[float] = 0.0, range: float | None = None,
                 seed: SeedsLike | None = None, readout: str = "latest") -> None:
        super().__init__(rate_hz=rate_hz, seed=seed, readout=readout)
        self.mount_height = check_number(mount_height, "accelerometer mount_height (m)",
                                    non_negative=True)
        white_noise_std(noise_std=noise_std, noise_density=noise_density, rate_hz=1.0,
                        what="accelerometer")  # validate now
        self.noise_std_setting = _level(noise_std, "accelerometer noise_std")
        self.noise_density = _level(noise_density, "accelerometer noise_density")
        self.bias = _pair(bias, "accelerometer bias (m/s^2)")
        self.range = None if range is None else check_number(range, "accelerometer range (m/s^2)",
                                                        positive=True)
        if (_any(self.noise_std_setting) or _any(self.noise_density)) and seed is None:
            raise ConfigError("accelerometer has noise but no seed; give it a seed")

    def _reset_state(self) -> None:
        self.noise_std = _per_robot(
            white_noise_std(noise_std=self.noise_std_setting, noise_density=self.noise_density,
                            rate_hz=1.0 / self.period, what="accelerometer"),
            self.batch, "accelerometer noise")
        _needs(self._geometry, "gravity", self.name, "an accelerometer needs a physical robot")

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return {**super().describe(), "mount_height": self.mount_height,
                "noise_std": _jsonable(self.noise_std_setting),
                "noise_density": _jsonable(self.noise_density),
                "bias": self.bias.tolist(), "range": self.range}


class Gyro(Sensor):
    """Two-axis rate gyro on the body: pitch and yaw rate.

    ``gyro_pitch = clip(lowpass(phi_dot) + b_p + n)``, ``gyro_yaw = clip(lowpass(psi_dot
    cos(phi)) + b_y + n)`` (the yaw gyro's axis is the body's up axis, which tilts with the
    body). The low-pass is first order with corner ``bandwidth_hz``, discretised as
    :class:`TiltSensor`'s (exact for an input linear between samples, starting settled on
    the first sample). Each bias is a constant plus a random walk. ``n`` is white noise of
    standard deviation ``hypot(noise, resolution)`` per sample: the ``noise_std`` /
    ``noise_density`` term and the ``resolution`` term are independent, so they add in
    quadrature.

    Parameters
    ----------
    rate_hz : float or None
        Sample rate, Hz (None: every controller tick).
    readout : {"latest", "mean"}
        Faster than the controller: the latest sample, or the mean of those since the last
        tick (module docstring).
    noise_std, noise_density : float or sequence of float, optional
        White noise: rad/s per sample, or rad/s/sqrt(Hz); one value, or one per robot.
    bias : float or (float, float)
        Initial bias (pitch, yaw), rad/s.
    bias_random_walk : float
        Bias random walk, rad/s/sqrt(s) (>= 0).
    range : float, optional
        Saturation, +/- rad/s; None for none.
    bandwidth_hz : float, optional
        First-order low-pass corner, Hz (Lee, Kim and Kwak (KAIST): 7 Hz); None for none.
    resolution : float or sequence of float
        Data-sheet resolution, rad/s, modelled as :class:`TiltSensor` models its resolution: white
        noise of that rms per sample, whatever the sample rate (Lee, Kim and Kwak (KAIST): 0.1
        deg/s). Not quantisation. One value, or one per robot.
    seed : int, SeedSequence, Generator or sequence of int / SeedSequence, optional
        Random stream for the batch, or one per robot (module docstring); required when
        there is noise, resolution or a random walk.
    """

    name = "gyro"
    keys = ("gyro_pitch", "gyro_yaw")

    def __init__(self, *, rate_hz: float | None, noise_std: Level | None = None,
                 noise_density: Level | None = None, bias: float | Sequence[float] = 0.0,
                 bias_random_walk: float = 0.0, range: float | None = None,
                 bandwidth_hz: float | None = None, resolution: Level = 0.0,
                 seed: SeedsLike | None = None, readout: str = "latest") -> None:
        super().__init__(rate_hz=rate_hz, seed=seed, readout=readout)
        white_noise_std(noise_std=noise_std, noise_density=noise_density, rate_hz=1.0,
                        what="gyro")
        self.noise_std_setting = _level(noise_std, "gyro noise_std")
        self.noise_density = _level(noise_density, "gyro noise_density")
        self.bias0 = _pair(bias, "gyro bias (rad/s)")
        self.bias_random_walk = check_number(bias_random_walk, "gyro bias_random_walk "
                                        "(rad/s/sqrt(s))", non_negative=True)
        self.range = None if range is None else check_number(range, "gyro range (rad/s)",
                                                        positive=True)
        self.bandwidth_hz = None if bandwidth_hz is None else check_number(
            bandwidth_hz, "gyro bandwidth_hz (Hz)", positive=True)
        self.resolution = _level(resolution, "gyro resolution (rad/s rms)")
        if (_any(self.noise_std_setting) or _any(self.noise_density)
                or _any(self.resolution) or self.bias_random_walk) and seed is None:
            raise ConfigError("gyro has noise, resolution or a bias random walk but no seed; "
                              "give it a seed")

    def _reset_state(self) -> None:
        white = white_noise_std(noise_std=self.noise_std_setting,
                                noise_density=self.noise_density,
                                rate_hz=1.0 / self.period, what="gyro")
        # independent white terms add in quadrature; hypot(s, 0) == s exactly
        if isinstance(white, np.ndarray) or isinstance(self.resolution, np.ndarray):
            self.noise_std = _per_robot(np.hypot(white, self.resolution), self.batch,
                                        "gyro noise and resolution")
        else:
            self.noise_std = math.hypot(white, self.resolution)

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return {**super().describe(), "noise_std": _jsonable(self.noise_std_setting),
                "noise_density": _jsonable(self.noise_density), "bias": self.bias0.tolist(),
                "bias_random_walk": self.bias_random_walk, "range": self.range,
                "bandwidth_hz": self.bandwidth_hz, "resolution": _jsonable(self.resolution)}


class TiltSensor(Sensor):
    """Inclinometer: tilt from the true vertical, band-limited, with resolution noise and a
    saturating range (Lee, Kim and Kwak (KAIST): 0.05 deg rms, 125 Hz, +/-20 deg).

    ``tilt = clip(lowpass(theta) + n, -range, range)`` where ``theta`` is the body's tilt
    from gravity's vertical in its pitch plane (``phi`` on level ground, about
    ``phi - slope cos(psi)`` on a slope) and the low-pass is first order with corner
    ``bandwidth_hz``, discretised exactly for an input linear between samples (first-order
    hold; no half-sample lag), starting settled on the first sample. ``n`` is white noise
    of rms ``resolution`` per sample, whatever the sample rate (:class:`Gyro` reads its
    ``resolution`` the same way).

    Parameters
    ----------
    rate_hz : float or None
        Sample rate, Hz (None: every controller tick).
    readout : {"latest", "mean"}
        Faster than the controller: the latest sample, or the mean of those since the last
        tick (module docstring).
    resolution : float or sequence of float
        RMS resolution noise, rad (Lee, Kim and Kwak (KAIST): 0.05 deg); one value, or one per
        robot.
    bandwidth_hz : float, optional
        First-order low-pass corner, Hz (Lee, Kim and Kwak (KAIST): 125 Hz); None for none.
    range : float, optional
        Linear range, +/- rad (Lee, Kim and Kwak (KAIST): 20 deg); the output saturates beyond it.
    seed : int, SeedSequence, Generator or sequence of int / SeedSequence, optional
        Random stream for the batch, or one per robot (module docstring); required when
        resolution > 0.
    """

    name = "tilt"
    keys = ("tilt",)

    def __init__(self, *, rate_hz: float | None, resolution: Level,
                 bandwidth_hz: float | None = None, range: float | None = None,
                 seed: SeedsLike | None = None, readout: str = "latest") -> None:
        super().__init__(rate_hz=rate_hz, seed=seed, readout=readout)
        self.resolution = _level(resolution, "tilt resolution (rad rms)")
        self.bandwidth_hz = None if bandwidth_hz is None else check_number(
            bandwidth_hz, "tilt bandwidth_hz (Hz)", positive=True)
        self.range = None if range is None else check_number(range, "tilt range (rad)",
                                                        positive=True)
        if _any(self.resolution) and seed is None:
            raise ConfigError("tilt sensor has resolution noise but no seed; give it a seed")

    def _reset_state(self) -> None:
        _per_robot(self.resolution, self.batch, "tilt resolution")  # type: ignore[arg-type]

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return {**super().describe(), "resolution": _jsonable(self.resolution),
                "bandwidth_hz": self.bandwidth_hz, "range": self.range}


class WheelEncoders(Sensor):
    """Incremental wheel encoders: each wheel's angle relative to the body, quantised.

    ``theta_L,R = (x -/+ L psi) / R - phi`` (the contract's relative angle; zero when
    upright at ``x = psi = 0``, as if the encoders were zeroed there), read as
    ``floor(theta / q) q`` with ``q = 2 pi / counts_per_rev``: a counter holds whole counts.
    Speeds differenced from it are quantised to ``q / dt``.

    The wheel radius R and half track L are the plant's: a physical model's own (per robot),
    or, for a model without physical parameters (a published linear model), the
    ``wheel_radius`` and ``half_track`` given here. Giving them for a physical model is an
    error (two values for one quantity).

    Parameters
    ----------
    rate_hz : float or None
        Sample rate, Hz (None: every controller tick).
    readout : {"latest", "mean"}
        Faster than the controller: the latest sample, or the mean of those since the last
        tick (module docstring).
    counts_per_rev : int
        Counts per wheel revolution, after any quadrature decoding and gearing (the Arduino
        adaptive-PD paper: 1024).
    wheel_radius, half_track : float, optional
        R and L, m (> 0), both or neither: the geometry of a robot whose model has none.
    """

    name = "encoders"
    keys = ("wheel_left", "wheel_right")

    def __init__(self, *, rate_hz: float | None, counts_per_rev: int,
                 wheel_radius: float | None = None, half_track: float | None = None,
                 readout: str = "latest") -> None:
        super().__init__(rate_hz=rate_hz, seed=None, readout=readout)
        if isinstance(counts_per_rev, bool) or not isinstance(counts_per_rev,
                                                              (int, np.integer)) \
                or counts_per_rev < 1:
            raise ConfigError(f"encoders counts_per_rev must be a positive integer; got "
                              f"{counts_per_rev!r}")
        self.counts_per_rev = int(counts_per_rev)
        if (wheel_radius is None) != (half_track is None):
            raise ConfigError(f"encoders: give wheel_radius and half_track (m) together; got "
                              f"wheel_radius={wheel_radius!r}, half_track={half_track!r}")
        self.wheel_radius = None if wheel_radius is None else check_number(
            wheel_radius, "encoders wheel_radius (m)", positive=True)
        self.half_track = None if half_track is None else check_number(
            half_track, "encoders half_track (m)", positive=True)

    @property
    def step(self) -> float:
        """Quantisation step, rad."""
        return 2.0 * math.pi / self.counts_per_rev

    def _reset_state(self) -> None:
        if self.wheel_radius is not None:
            if "wheel_radius" in self._geometry:
                raise ConfigError(
                    f"encoders: the robot's model has its own wheel radius and half track; "
                    f"wheel_radius = {self.wheel_radius:g} m and half_track = "
                    f"{self.half_track:g} m are only for a model without physical parameters "
                    f"(a published linear model). Remove them")
            self._R = np.full(self.batch, self.wheel_radius)
            self._L = np.full(self.batch, self.half_track)
            return
        remedy = "give the encoders wheel_radius and half_track (m)"
        self._R = _needs(self._geometry, "wheel_radius", self.name, remedy)
        self._L = _needs(self._geometry, "half_track", self.name, remedy)

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return {**super().describe(), "counts_per_rev": self.counts_per_rev,
                "wheel_radius": self.wheel_radius, "half_track": self.half_track}


class SensorSuite:
    """The sensors fitted to a robot, read together at every controller tick.

    Parameters
    ----------
    sensors : sequence of Sensor
        At most one sensor per measurement key.
    """

    def __init__(self, sensors: Sequence[Sensor]) -> None:
        self.sensors = tuple(sensors)
        seen: dict[str, str] = {}
        for sensor in self.sensors:
            if not isinstance(sensor, Sensor):
                raise ConfigError(f"sensors must be Sensor objects; got "
                                  f"{type(sensor).__name__}")
            for key in sensor.keys:
                if key in seen:
                    raise ConfigError(f"measurement {key!r} would come from two sensors "
                                      f"({seen[key]} and {sensor.name}); fit one")
                seen[key] = sensor.name

    @property
    def keys(self) -> tuple[str, ...]:
        """Every measurement key produced, in sensor order."""
        return tuple(k for s in self.sensors for k in s.keys)

    @property
    def needs_derivative(self) -> bool:
        """True if a sensor needs the state derivative."""
        return any(s.needs_derivative for s in self.sensors)

    def by_name(self) -> dict[str, Sensor]:
        """The sensors by name."""
        return {s.name: s for s in self.sensors}

    def reset(self, batch: int, *, dt: float, geometry: Mapping[str, np.ndarray]) -> None:
        """:meth:`Sensor.reset` every sensor."""
        for sensor in self.sensors:
            sensor.reset(batch, dt=dt, geometry=geometry)

    def describe(self) -> list[dict[str, Any]]:
        """JSON-ready settings of every sensor."""
        return [s.describe() for s in self.sensors]
