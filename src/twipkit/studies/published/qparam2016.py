"""The Q-parameterisation paper (2016): published design and claims.

The paper prints no numeric plant parameters (its model is Grasser et al.'s JOE, eq. 2-4);
everything below is as printed in section 4 (design) and section 5 (simulations). Gains are
the MATLAB printouts, whose last printed digit fixes their precision.
"""

from __future__ import annotations

__all__ = [
    "CITATION",
    "CLAIMS",
    "F1",
    "F1_SCALE",
    "F2",
    "F2_SCALE",
    "K_DEN",
    "K_NUM",
    "OBSERVER_POLES",
    "POLES",
    "SPEC",
    "Q",
]

CITATION = ("the Q-parameterisation paper (2016): 'Q-parameterization control method for a "
            "class of two wheel mobile robot', J. Adv. Res. Appl. Mech., 2016")

#: Section 4: specification and what the paper derives from it (zeta rounded from 0.5912).
SPEC = {
    "overshoot_percent": 10.0,
    "settling_s": 0.1,
    "zeta": 0.6,
    "omega_n": 66.67,        # rad/s, 4 / (zeta ts)
    "extra_pole_factors": (6.0, 10.0),  # -240, -400 against the dominant real part -40
}

#: Section 4: state-feedback poles s1 (rad/s) and observer poles s2.
POLES = (complex(-40, 53.33), complex(-40, -53.33), -240.0, -400.0)
OBSERVER_POLES = (-600.0, -800.0, -1000.0, -1200.0)

#: Section 4, MATLAB printout "f1 = 1.0e+07 *": state feedback on (X, v, theta, omega).
F1_SCALE = 1e7
F1 = (-3.7782, -0.0932, 1.3158, 0.0312)

#: Section 4, "f2 = 1.0e+10 *": observer gain (position measured).
F2_SCALE = 1e10
F2 = (0.0000, 0.0005, 0.0245, 5.1689)

#: Section 4: the scalar free parameter Q = Y(0) / Nt(0) "for its plant".
Q = 3.4459e10

#: Section 4, eq. 12: the resulting K(s), coefficients highest power first.
K_NUM = (-1.603e18, -5.644e17, -1.33e18, -4.65e17, -1.58e19)
K_DEN = (1.0, 4320.0, 2.075e18, 7.301e17, 0.0)

#: Section 5 (Fig. 2-3, 5-10) and section 6: the qualitative claims of the comparison.
CLAIMS = {
    "stabilises": True,                  # abstract, section 6
    "better_disturbance_rejection": True,  # section 5 (Fig. 2, 6), section 6
    "faster_response": True,             # section 5 (Fig. 7-10)
    "lqr_tilt_smoother": True,           # section 5 (Fig. 7-8)
    "initial_control_spike": True,       # section 5 (Fig. 3): effort not constrained
}
