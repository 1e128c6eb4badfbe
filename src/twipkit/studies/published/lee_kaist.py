"""Lee, Kim, Kim and Kwak (KAIST): published model, LQR gain, poles, sensors, claims.

Comparison targets for :mod:`twipkit.studies.lee_kaist` -- never output. The paper's extracted
text lost every minus sign; magnitudes are given here as printed, and the
signs in twipkit's conventions are set where they are used (the preset
``src/twipkit/presets/lee_kaist.toml`` for A and B; the study for the gain).
"""

from __future__ import annotations

__all__ = [
    "CITATION",
    "CLAIMS",
    "FUTURE_WORK",
    "GYRO",
    "K_ROW2_PHI_DOT",
    "POLES",
    "TILT_SENSOR",
    "A",
    "B",
    "K",
]

CITATION = ("D. Y. Lee, Y. H. Kim, B. S. Kim, Y. K. Kwak (KAIST): 'Dynamics and Control of "
            "Non-holonomic Two Wheeled Inverted Pendulum Robot'")

#: Section 4, eq. 4: the non-zero entries of A beyond the two kinematic 1's, magnitudes.
#: State order (q1, q1', q3, q3', q4, q4') = (x, v, psi, psi_dot, phi, phi_dot), twipkit's.
A = {"A(v,phi)": 1.885, "A(phi',phi)": 25.77}

#: Section 4, eq. 5: per-wheel input entries, magnitudes (the yaw entry changes sign between
#: the wheels).
B = {"B(v)": 3.213, "B(psi')": 31.22, "B(phi')": 12.19}

#: Section 4, eq. 8: the LQR gain, magnitudes, state order (x, v, psi, psi', phi, phi');
#: both rows print the same magnitudes except the last entry of the second row.
K = (3.1623, 4.1756, 1.5811, 0.7481, 11.7320, 2.0908)
#: Section 4, eq. 8: the second row's phi' entry as printed (the first row's is 2.0908).
K_ROW2_PHI_DOT = 2.0988

#: Section 4, eq. 9: the printed closed-loop poles, rad/s (complex pairs once, +imag).
POLES = (complex(-11.4653, 7.3506), complex(-1.1780, 0.8080), -44.1030, -2.2389)

#: Section 2, Table 1: the tilt sensor (inclinometer).
TILT_SENSOR = {"resolution_deg_rms": 0.05, "bandwidth_hz": 125.0,
                       "linear_range_deg": 20.0, "sensitivity_mV_per_deg": 35.0,
                       "sensitivity_tolerance_mV_per_deg": 2.0}
#: Section 2, Table 1: the rate gyroscope (tilt rate).
GYRO = {"resolution_deg_s": 0.1, "bandwidth_hz": 7.0, "linear_range_deg_s": 80.0,
                "sensitivity_mV_per_deg_s": 20.4}

#: The paper's qualitative claims, by key: (statement, where).
CLAIMS = {
    "lqr_stable": ("the LQR closed loop is stable (poles in the left half-plane)",
                   "section 4, eq. 9"),
    "independent_sensing": ("tilt and tilt rate measured independently by the tilt sensor "
                            "and the gyro (no integration of the gyro)", "section 2"),
    "balancing": ("upright balancing from a constant inclined initial angle",
                  "section 5, Fig. 4"),
    "rectilinear": ("follows the rectilinear velocity reference quite well",
                    "section 5, Fig. 5"),
    "reaction_delay": ("with a reaction time delay to the reference", "section 5, Fig. 5"),
    "spinning": ("spins (angular velocity) on a fixed world position", "section 5, Fig. 6"),
}

#: Section 6: named as future work, nothing to reproduce.
FUTURE_WORK = ("a dynamic model on uneven terrain, with the friction between the "
                       "drive wheels and the ground", "section 6")
