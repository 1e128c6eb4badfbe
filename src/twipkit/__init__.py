"""twipkit: two-wheeled inverted pendulum robots from physics to a verified controller.

State vector (SI units), in this order::

    x        m      distance travelled by the axle midpoint along the heading
    v        m/s    its rate
    psi      rad    yaw, positive turning left (counter-clockwise seen from above)
    psi_dot  rad/s
    phi      rad    tilt from vertical, positive leaning forward (toward +x)
    phi_dot  rad/s

Inputs: ``left``, ``right`` wheel torques (N m) or, with a motor model, motor voltages (V).
Disturbances: ``f_body``, ``f_left``, ``f_right`` (N, horizontal, along the heading).
"""

from twipkit.errors import ConfigError, DesignError, ParameterError, SimulationError, TwipError
from twipkit.names import DISTURBANCE_NAMES, INPUT_NAMES, STATE_NAMES

__version__ = "0.1.0"

__all__ = [
    "DISTURBANCE_NAMES",
    "INPUT_NAMES",
    "STATE_NAMES",
    "ConfigError",
    "DesignError",
    "ParameterError",
    "SimulationError",
    "TwipError",
    "__version__",
]
