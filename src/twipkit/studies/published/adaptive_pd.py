"""The Arduino adaptive-PD robot (two-level adaptive PD on an Arduino UNO): published hardware,
gains and results.

Everything the paper states that a reproduction can be measured against. The paper prints no
number for any response (no settling time, overshoot or angle); its results are qualitative
(Table 1, the text around Figs. 8-17), so most entries here are words or booleans.
"""

from __future__ import annotations

__all__ = [
    "CITATION",
    "COMPLEMENTARY",
    "DRIVING",
    "HARDWARE",
    "PD_GAINS",
    "TABLE1",
    "TABLE1_CONTROLLERS",
]

CITATION = ("the Arduino adaptive-PD robot: 'Design Implementation of a Two Wheel Self Balancing "
            "Robot with a Two Level Adaptive Control' (Arduino UNO robot)")

#: Section 4.1: the hardware.
HARDWARE = {
    "controller": "Arduino UNO",
    "motor_rated_voltage_V": 24.0,
    "motor_rated_speed_rpm": 6118.0,
    "gear_ratio": 46.0,
    "encoder_counts_per_rev": 1024,        # "can sense the change of 0.35 deg at least"
    "accelerometer": "ADXL335, 300 mV/g at 3 V",
    "gyro": "IDG500 (XOUT)",
    "motor_battery": "12 V 2.3 Ah",
    "logic_battery": "12 V 1.2 Ah",
}

#: Section 4.2, eq. 2 and Figs. 8-11: a = tau / (tau + dt); the four coefficients compared and
#: what the text says of each ("delay" and "distortion" are the paper's words).
COMPLEMENTARY = {
    "coefficients": (0.90, 0.85, 0.80, 0.75),
    "chosen": 0.80,
    "figures": {0.90: "Fig. 8", 0.85: "Fig. 9", 0.80: "Fig. 10", 0.75: "Fig. 11"},
    # Fig. 8 (0.90): distortion filtered most, delay high; Fig. 9 (0.85): delay decreases but
    # remains significant; Fig. 10 (0.80): delay further decreased; Fig. 11 (0.75): delay
    # decreased even further, "the distortion is too high and higher frequency components are
    # visible". 0.80: "a good compromise between distortion and delay".
    "delay_decreases_with_smaller_a": True,
    "distortion_increases_with_smaller_a": True,
}

#: Figs. 13 and 14: the two published PD sets, in the robot's PWM units (error in degrees,
#: output in 8-bit analogWrite counts). kd multiplies eq. 5's e_d = (e(k) - e(k-1)) / dt; the
#: paper does not state dt's unit or value.
PD_GAINS = {
    "PD_7_20": {"kp": 7.0, "kd": 20.0, "source": "Fig. 13"},
    "PD_4_40": {"kp": 4.0, "kd": 40.0, "source": "Fig. 14"},
}

#: Table 1's rows in the paper's order: (row label, twipkit.control.pid.adaptive_pd_gains kind).
#: The paper's single "PD" row is tested with both published PD sets.
TABLE1_CONTROLLERS = (
    ("P", "P"),
    ("PD (kp 7, kd 20)", "PD_7_20"),
    ("PD (kp 4, kd 40)", "PD_4_40"),
    ("PI", "PI"),
    ("PID", "PID"),
    ("2-level adaptive PD (untuned)", "adaptive_untuned"),
    ("2-level adaptive PD (tuned)", "adaptive_tuned"),
)

#: Table 1, "System Response on Different Parameters": kind -> (robot balance, overshoots,
#: resistance against opposite forces). None where the paper prints "-".
TABLE1 = {
    "P": (True, "present", True),
    "PD_7_20": (True, "reduced", False),
    "PD_4_40": (True, "reduced", False),
    "PI": (False, None, None),
    "PID": (True, "increases", True),
    "adaptive_untuned": (True, "reduced", True),
    "adaptive_tuned": (True, "minimized", True),
}

#: Section "Robot Movement", Fig. 17: the outer speed loop.
DRIVING = {
    # "If the robot is to be only balanced at its position the speed reference is set to zero."
    "balance_speed_reference_mps": 0.0,
    # "The error limit block saturates the error to a specified range to limit the effect of
    # the speed loop on the balancing ... in case large speed error occurs, the balancing
    # control loop will be disturbed and may cause the robot to fall."
    "error_limit_protects_balance": True,
    # "... the speed control loop generates a ramp reference for the position control loop,
    # which is tracked by it, thus making the robot move."
    "robot_moves_forward": True,
}
