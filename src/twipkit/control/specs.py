"""Time-domain specifications -> damping ratio, natural frequency and closed-loop poles.

The two model-based papers design their state feedback the textbook way (Muhammad et al. 2013, eq.
24-26, the Q-parameterisation paper (2016), section 4): a percent overshoot fixes the damping ratio
of a dominant second-order pair, a settling time fixes its natural frequency, and the remaining
poles are put a few times
further left::

    Mp = exp(-pi zeta / sqrt(1 - zeta^2))            (Muhammad et al. 2013, eq. 25)
    ts = 4 / (zeta omega_n)                          (Muhammad et al. 2013, eq. 26, 2 % criterion)
    p1,2 = -zeta omega_n +/- j omega_n sqrt(1 - zeta^2)

Muhammad et al. 2013: 10 %, 10 s -> zeta 0.5912, omega_n 0.6767 rad/s, poles -0.4 +/- 0.5458j, extra
poles -4, -4, -8, -8 (10 and 20 times the dominant real part). The Q-parameterisation paper (2016)
rounds zeta to 0.6 before computing omega_n: 10 %, 0.1 s -> omega_n 66.67 rad/s, poles -40 +/-
53.33j, extra poles -240, -400 (6 and 10 times the dominant real part).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from twipkit.errors import DesignError

__all__ = [
    "MUHAMMAD2013_EXTRA_FACTORS",
    "QPARAM2016_EXTRA_FACTORS",
    "SecondOrderSpec",
    "damping_from_overshoot",
    "design_spec",
    "overshoot_from_damping",
    "settling_factor",
]

MUHAMMAD2013_EXTRA_FACTORS: tuple[float, ...] = (10.0, 10.0, 20.0, 20.0)
"""Muhammad et al. 2013, section IV: extra poles -4, -4, -8, -8 (10 and 20 times the real part)."""

QPARAM2016_EXTRA_FACTORS: tuple[float, ...] = (6.0, 10.0)
"""The Q-parameterisation paper (2016), section 4: extra poles -240, -400 (6 and 10 times -40)."""

_TEXTBOOK_FACTORS = {0.02: 4.0, 0.05: 3.0}


def damping_from_overshoot(overshoot: float) -> float:
    """Damping ratio of a second-order system with the given percent overshoot.

    Inverts Muhammad et al. 2013, eq. 25: ``zeta = -ln(Mp) / sqrt(pi^2 + ln(Mp)^2)`` with ``Mp`` the
    overshoot as a fraction.

    Parameters
    ----------
    overshoot : float
        Percent overshoot of the step response, in (0, 100).

    Returns
    -------
    float
        Damping ratio zeta, in (0, 1).
    """
    if not (isinstance(overshoot, (int, float)) and 0.0 < overshoot < 100.0):
        raise DesignError(f"overshoot must be a percentage strictly between 0 and 100 (an "
                          f"underdamped dominant pair); got {overshoot!r}")
    log_mp = math.log(overshoot / 100.0)
    return -log_mp / math.sqrt(math.pi**2 + log_mp**2)


def overshoot_from_damping(zeta: float) -> float:
    """Percent overshoot of a second-order system with damping ratio ``zeta`` in (0, 1)."""
    if not (0.0 < zeta < 1.0):
        raise DesignError(f"damping ratio must lie strictly between 0 and 1; got {zeta!r}")
    return 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))


def settling_factor(*, zeta: float, criterion: float = 0.02, rule: str = "textbook") -> float:
    """The number ``c`` in ``ts = c / (zeta omega_n)``.

    Parameters
    ----------
    zeta : float
        Damping ratio (used by the ``"envelope"`` rule only).
    criterion : float
        Settling band as a fraction of the final value (0.02 = 2 %).
    rule : {"textbook", "envelope"}
        ``"textbook"``: 4 for a 2 % band and 3 for 5 % (what both papers use, Muhammad et al. 2013
        eq. 26). ``"envelope"``: the time the decay envelope
        ``exp(-zeta omega_n t) / sqrt(1 - zeta^2)`` takes to enter the band,
        ``c = ln(1 / (criterion sqrt(1 - zeta^2)))``; any band in (0, 1).
    """
    if rule == "textbook":
        for band, factor in _TEXTBOOK_FACTORS.items():
            if math.isclose(criterion, band):
                return factor
        raise DesignError(f"the textbook settling rule knows the 2 % and 5 % bands "
                          f"(criterion 0.02 or 0.05); got criterion {criterion!r}; use "
                          f"rule='envelope' for another band")
    if rule == "envelope":
        if not (0.0 < criterion < 1.0):
            raise DesignError(f"settling criterion must be a fraction in (0, 1); got "
                              f"{criterion!r}")
        return math.log(1.0 / (criterion * math.sqrt(1.0 - zeta**2)))
    raise DesignError(f"settling rule must be 'textbook' or 'envelope'; got {rule!r}")


@dataclass(frozen=True)
class SecondOrderSpec:
    """A dominant second-order pole pair designed from overshoot and settling time.

    Attributes
    ----------
    overshoot : float
        Requested percent overshoot.
    settling_time : float
        Requested settling time, s.
    criterion : float
        Settling band (fraction of the final value).
    rule : str
        Settling rule (see :func:`settling_factor`).
    zeta : float
        Damping ratio actually used (after any rounding).
    omega_n : float
        Natural frequency, rad/s.
    """

    overshoot: float
    settling_time: float
    criterion: float
    rule: str
    zeta: float
    omega_n: float

    @property
    def sigma(self) -> float:
        """Decay rate ``zeta omega_n`` of the dominant pair, 1/s."""
        return self.zeta * self.omega_n

    @property
    def omega_d(self) -> float:
        """Damped natural frequency ``omega_n sqrt(1 - zeta^2)``, rad/s."""
        return self.omega_n * math.sqrt(1.0 - self.zeta**2)

    @property
    def dominant_poles(self) -> np.ndarray:
        """The pair ``-sigma +/- j omega_d`` (positive imaginary part first), rad/s."""
        return np.array([complex(-self.sigma, self.omega_d), complex(-self.sigma, -self.omega_d)])

    def poles(self, extra_factors: Sequence[float] = ()) -> np.ndarray:
        """Dominant pair followed by real poles at ``factor * (-sigma)``.

        Parameters
        ----------
        extra_factors : sequence of float
            How many times further left than the dominant real part each extra pole lies
            (each > 0), e.g. :data:`MUHAMMAD2013_EXTRA_FACTORS` -> -4, -4, -8, -8.
        """
        factors = [float(f) for f in extra_factors]
        bad = [f for f in factors if not (np.isfinite(f) and f > 0)]
        if bad:
            raise DesignError(f"extra pole factors must be positive numbers; got {bad}")
        extra = [complex(-f * self.sigma, 0.0) for f in factors]
        return np.concatenate([self.dominant_poles, np.array(extra, dtype=complex)])


def design_spec(*, overshoot: float, settling_time: float, criterion: float = 0.02,
                rule: str = "textbook", zeta_decimals: int | None = None) -> SecondOrderSpec:
    """Damping ratio, natural frequency and dominant poles from overshoot and settling time.

    Parameters
    ----------
    overshoot : float
        Percent overshoot, in (0, 100).
    settling_time : float
        Settling time, s (> 0).
    criterion : float
        Settling band; 0.02 (2 %) as both papers use.
    rule : {"textbook", "envelope"}
        Settling rule, see :func:`settling_factor`. ``"textbook"`` with 2 % gives
        ``omega_n = 4 / (zeta ts)`` (Muhammad et al. 2013, eq. 26).
    zeta_decimals : int, optional
        Round zeta to this many decimals before computing omega_n. The Q-parameterisation paper
        (2016) uses 1 (zeta 0.5912 -> 0.6, so 0.1 s gives omega_n = 66.67 rad/s); Muhammad et al.
        2013 uses none.

    Returns
    -------
    SecondOrderSpec

    Examples
    --------
    >>> s = design_spec(overshoot=10, settling_time=10)
    >>> round(s.zeta, 4), round(s.omega_n, 4)
    (0.5912, 0.6766)
    >>> design_spec(overshoot=10, settling_time=0.1, zeta_decimals=1).dominant_poles.round(2)
    array([-40.+53.33j, -40.-53.33j])
    """
    if not (isinstance(settling_time, (int, float)) and np.isfinite(settling_time)
            and settling_time > 0):
        raise DesignError(f"settling time must be a positive number of seconds; got "
                          f"{settling_time!r}")
    zeta = damping_from_overshoot(overshoot)
    if zeta_decimals is not None:
        zeta = round(zeta, int(zeta_decimals))
        if not (0.0 < zeta < 1.0):
            raise DesignError(f"rounding zeta to {zeta_decimals} decimals gives {zeta}, not "
                              f"in (0, 1); use more decimals")
    factor = settling_factor(zeta=zeta, criterion=criterion, rule=rule)
    omega_n = factor / (zeta * settling_time)
    return SecondOrderSpec(overshoot=float(overshoot), settling_time=float(settling_time),
                           criterion=float(criterion), rule=rule, zeta=zeta, omega_n=omega_n)
