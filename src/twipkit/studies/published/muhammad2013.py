"""Muhammad et al. 2013: published models, gains and simulation results."""

from __future__ import annotations

import math

__all__ = [
    "A_TABLE",
    "B_TABLE",
    "CITATION",
    "DOUBLED",
    "GAIN_ORDER",
    "MISPRINTED_B",
    "PREMISES",
    "PUSH",
    "SPEC",
    "TRACKING",
    "K",
    "N",
]

CITATION = "Muhammad, Buyamin, Ahmad, Nawawi, Bature, IJMME-IJENS 13(5), 2013"

#: Section III.2, eq. 10-11: (model, phi_i, phi_dot_i, |A(v,phi)|, |A(v,phi')|, |A(phi',phi)|,
#: |A(phi',phi')|). Model 2 is not printed.
A_TABLE = [
    (1, 0.0, 0.0, 5.2045, 0.0, 26.6118, 0.0),
    (3, math.pi / 18, 0.0, 5.02, 0.0, 26.0643, 0.0),
    (4, math.pi / 18, 6.0, 5.02, 0.3069, 26.0643, 0.5358),
    (5, math.pi / 9, 0.0, 4.5114, 0.0, 24.5483, 0.0),
    (6, math.pi / 9, 6.0, 4.5114, 0.5784, 24.5483, 0.9632),
    (7, math.pi / 6, 0.0, 3.8001, 0.0, 22.4366, 0.0),
    (8, math.pi / 6, 6.0, 3.8001, 0.7929, 22.4366, 1.217),
    (9, 2 * math.pi / 9, 0.0, 3.011, 0.0, 20.0978, 0.0),
    (10, 2 * math.pi / 9, 6.0, 3.011, 0.9469, 20.0978, 1.2856),
    (11, 5 * math.pi / 18, 0.0, 2.2394, 0.0, 17.8138, 0.0),
    (12, 5 * math.pi / 18, 6.0, 2.2394, 1.0492, 17.8138, 1.1953),
    (13, math.pi / 3, 0.0, 1.5395, 0.0, 15.7435, 0.0),
    (14, math.pi / 3, 6.0, 1.5395, 1.1126, 15.7435, 0.986),
]

#: Per-wheel input entries (|B(v)|, |B(psi')|, |B(phi')|) for the model pairs (eq. 10-11).
B_TABLE = {
    (1, 2): (1.0549, 2.7633, 2.4270),
    (3, 4): (1.0357, 2.6834, 2.3652),
    (5, 6): (0.9840, 2.4772, 2.1958),
    (7, 8): (0.9116, 2.2163, 1.9566),
    (9, 10): (0.8332, 1.9627, 1.6886),
    (11, 12): (0.7290, 1.7496, 1.6295),  # misprinted: eq. 7-9 give 0.759 and 1.422
    (13, 14): (0.6949, 1.5876, 1.1732),
}
MISPRINTED_B = {(11, 12)}

#: Premise points (phi_i, phi_dot_i) of models 1..14 (eq. 10-11).
PREMISES = [(i * math.pi / 18, rate) for i in range(7) for rate in (0.0, 6.0)]

#: Section IV: printed per-wheel gains K_i, order (phi', phi, psi', psi, v, x), magnitudes.
K = [
    (3.0746, 14.3532, 2.1713, 5.7902, 1.0068, 0.4744),
    (2.9521, 10.3608, 2.1713, 5.7902, 0.7249, 0.3416),
    (3.1561, 14.6131, 2.2360, 5.9626, 1.0281, 0.4844),
    (3.0405, 14.5391, 2.2360, 5.9626, 1.0227, 0.4844),
    (3.4036, 15.3971, 2.4221, 6.4589, 1.0911, 0.5141),
    (3.1791, 15.2387, 2.4221, 6.4589, 1.0794, 0.5141),
    (3.8274, 16.7434, 2.7072, 7.2192, 1.1943, 0.5627),
    (3.5075, 16.4780, 2.7072, 7.2192, 1.1752, 0.5627),
    (4.4480, 18.7145, 3.0570, 8.1520, 1.3332, 0.6282),
    (4.0533, 18.3066, 3.0570, 8.1520, 1.3048, 0.6282),
    (4.6612, 18.7168, 3.4294, 9.1449, 1.5749, 0.7421),
    (4.2663, 17.9710, 3.4294, 9.1449, 1.5146, 0.7421),
    (6.4633, 25.1091, 3.7793, 10.0781, 1.7021, 0.8020),
    (6.0109, 24.2382, 3.7793, 10.0781, 1.6477, 0.8020),
]

#: Section IV, eq. 21: printed reference scaling N_i, same order as K.
N = [
    (3.0746, 9.3500, 2.1713, 5.7902, 1.0068, 0.4744),
    (2.9521, 9.4786, 2.1713, 5.7902, 0.7249, 0.3416),
    (3.1561, 9.5997, 2.2360, 5.9626, 1.0281, 0.4844),
    (3.0405, 9.5258, 2.2360, 5.9626, 1.0227, 0.4844),
    (3.4036, 10.3587, 2.4221, 6.4589, 1.0911, 0.5141),
    (3.1791, 10.2003, 2.4221, 6.4589, 1.0794, 0.5141),
    (3.8274, 11.6607, 2.7072, 7.2192, 1.1943, 0.5627),
    (3.8406, 11.3953, 2.7072, 7.2192, 1.1752, 0.5627),
    (4.4480, 13.5749, 3.0570, 8.1520, 1.3332, 0.6282),
    (4.4707, 13.1670, 3.0570, 8.1520, 1.3048, 0.6282),
    (4.6612, 13.9623, 3.4294, 9.1449, 1.5749, 0.7421),
    (4.6909, 13.2164, 3.4294, 9.1449, 1.5146, 0.7421),
    (6.4633, 19.8544, 3.7793, 10.0781, 1.7021, 0.8020),
    (6.5299, 18.9834, 3.7793, 10.0781, 1.6477, 0.8020),
]
#: Column order of K / N as state indices (phi', phi, psi', psi, v, x).
GAIN_ORDER = (5, 4, 3, 2, 1, 0)

#: Section IV: the design specification (eq. 24-26).
SPEC = {"overshoot_percent": 10.0, "settling_time_s": 10.0, "zeta": 0.5912,
                "omega_n": 0.6767, "dominant": (-0.4, 0.5458)}

#: Section V, tracking (v_d = 5 m/s, psi_d = pi/18, phi_0 = pi/6): both controllers.
TRACKING = {
    "tilt_settling_s": 8.5, "tilt_overshoot_percent": 12.8,
    "velocity_settling_s": 10.5, "velocity_overshoot_percent": 25.9,
    "yaw_settling_s": 1.5, "yaw_overshoot_percent": 0.0,
    "initial_torque_Nm": 4.0,  # magnitude, "near -4 N m" in the paper's sign
}
#: Section V, doubled body mass and inertia: conventional falls, proposed settles in < 14 s.
DOUBLED = {"conventional_falls": True, "proposed_balances": True,
                   "proposed_settling_max_s": 14.0}
#: Section V, a 30 N push while moving: conventional falls, proposed withstands it.
PUSH = {"force_N": 30.0, "conventional_falls": True, "proposed_withstands": True}
