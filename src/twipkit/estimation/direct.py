"""Direct sensing: the tilt and the tilt rate used as read, no filter blending them.

Lee, Kim and Kwak (KAIST) (section 2, Table 1) measures the tilt with an inclinometer and the tilt
rate with a
rate gyro, independently -- no gyro integration, no complementary or Kalman filter::

    phi     = tilt                                  (tilt_source = "tilt"), or
            = atan2(-accel_forward, accel_up)       (tilt_source = "accelerometer")
    phi_dot = gyro_pitch

with x, v, psi, psi_dot from the wheel encoders
(:class:`~twipkit.estimation.complementary.WheelOdometry`). A sensor's noise, bias and lag
pass straight into the estimate: the sensor models (bandwidth, resolution, range in
:mod:`twipkit.sim.sensors`) are the whole story.
"""

from __future__ import annotations

from typing import Any, Literal

from twipkit.estimation.complementary import TiltOdometryEstimator

__all__ = ["DirectEstimator"]


class DirectEstimator(TiltOdometryEstimator):
    """Full state estimate from the readings as read (estimator kind ``"direct"``).

    Parameters
    ----------
    dt : float
        Sample period, s.
    tilt_source : {"accelerometer", "tilt"}
        Where phi comes from: the accelerometer's static angle or an inclinometer's ``tilt``
        (Lee, Kim and Kwak (KAIST): ``"tilt"``).
    wheel_radius, half_track : float, optional
        R and L, m; required with ``encoders=True`` (the default).
    **options
        ``encoders``, ``yaw_rate``, ``rate_tau``
        (:class:`~twipkit.estimation.complementary.TiltOdometryEstimator`).
    """

    kind = "direct"

    def __init__(self, *, dt: float,
                 tilt_source: Literal["accelerometer", "tilt"] = "accelerometer",
                 wheel_radius: float | None = None, half_track: float | None = None,
                 **options: Any) -> None:
        super().__init__(dt=dt, tilt_source=tilt_source, wheel_radius=wheel_radius,
                         half_track=half_track, **options)
        self.reset(1)
