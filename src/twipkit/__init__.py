"""twipkit: two-wheeled inverted pendulum robots from physics to a verified controller.

The public API is at package level, imported on first use (``import twipkit`` itself loads
only the error classes and the names below)::

    import twipkit as tk

    model = tk.load_model("muhammad2013")                  # a Plant: TwipModel or LinearPlant
    design = tk.lqr(model.linearize(), q={"phi": 100, "x": 1, "psi": 1}, r=1)
    ctrl = tk.build_controller(model, {"kind": "scheduled"}, dt=1e-3)
    result = tk.simulate(model, ctrl, duration=5.0, x0=[0, 0, 0, 0, 0.2, 0])
    result = tk.run_scenario(tk.load_scenario("examples/muhammad2013_lqr.toml"))

State vector (SI units), in this order::

    x        m      distance travelled by the axle midpoint along the heading
    v        m/s    its rate
    psi      rad    yaw, positive turning left (counter-clockwise seen from above)
    psi_dot  rad/s
    phi      rad    tilt from vertical, positive leaning forward (toward +x)
    phi_dot  rad/s

Inputs: ``left``, ``right`` wheel torques (N m) or, with a motor model, motor voltages (V).
Disturbances: ``f_body``, ``f_left``, ``f_right`` (N, horizontal, along the heading).

>>> import twipkit as tk
>>> model = tk.load_model("muhammad2013")
>>> model.input_unit
'N m'
>>> ctrl = tk.build_controller(model, {"kind": "lqr", "q": {"phi": 100, "x": 1, "psi": 1}},
...                            dt=5e-3)
>>> result = tk.simulate(model, ctrl, duration=1.0, x0=[0, 0, 0, 0, 0.1, 0])
>>> result.status, bool(abs(result.states[0, -1, 4]) < 0.1)   # balanced: tilt back near 0
(('ok',), True)
"""

from __future__ import annotations

import importlib

from twipkit.errors import ConfigError, DesignError, ParameterError, SimulationError, TwipError
from twipkit.names import DISTURBANCE_NAMES, INPUT_NAMES, STATE_NAMES

__version__ = "0.1.0"

#: Public name -> the module that defines it (imported when the name is first used).
_LAZY: dict[str, str] = {
    # robots and models
    "load_robot": "twipkit.model.dynamics",
    "load_params": "twipkit.params",
    "list_presets": "twipkit.params",
    "RobotParams": "twipkit.params",
    "MotorParams": "twipkit.params",
    "load_model": "twipkit.model.dynamics",
    "TwipModel": "twipkit.model.dynamics",
    "LinearPlant": "twipkit.model.dynamics",
    "LinearModel": "twipkit.model.linear",
    "Plant": "twipkit.model.plant",
    "discretize_zoh": "twipkit.model.linear",
    # design
    "pole_placement": "twipkit.control.state_feedback",
    "pole_placement_decoupled": "twipkit.control.state_feedback",
    "pole_placement_mimo": "twipkit.control.state_feedback",
    "lqr": "twipkit.control.state_feedback",
    "design_from_gains": "twipkit.control.state_feedback",
    "reference_gain": "twipkit.control.state_feedback",
    "StateFeedbackDesign": "twipkit.control.state_feedback",
    "StateFeedbackController": "twipkit.control.state_feedback",
    "design_spec": "twipkit.control.specs",
    "SecondOrderSpec": "twipkit.control.specs",
    "design_schedule": "twipkit.control.scheduled",
    "muhammad2013_schedule": "twipkit.control.scheduled",
    "conventional_controller": "twipkit.control.scheduled",
    "GainSchedule": "twipkit.control.scheduled",
    "ScheduledController": "twipkit.control.scheduled",
    "qparam_design": "twipkit.control.youla",
    "optimize_q": "twipkit.control.youla",
    "QParamDesign": "twipkit.control.youla",
    "QParamController": "twipkit.control.youla",
    "PIDGains": "twipkit.control.pid",
    "DiscretePID": "twipkit.control.pid",
    "PIDBalanceController": "twipkit.control.pid",
    "ControllerUnits": "twipkit.control.pid",
    "SpeedLoop": "twipkit.control.pid",
    "YawLoop": "twipkit.control.pid",
    "TwoLevelSchedule": "twipkit.control.pid",
    "adaptive_pd_gains": "twipkit.control.pid",
    "adaptive_pd_controller": "twipkit.control.pid",
    "Controller": "twipkit.control.base",
    "build_controller": "twipkit.control.factory",
    "build_estimator": "twipkit.control.factory",
    # simulation
    "simulate": "twipkit.sim.engine",
    "SimResult": "twipkit.sim.result",
    "load_scenario": "twipkit.sim.scenario",
    "run_scenario": "twipkit.config.assembly",
    "Scenario": "twipkit.sim.scenario",
    # analysis
    "step_metrics": "twipkit.analysis.metrics",
    "StepMetrics": "twipkit.analysis.metrics",
    "simulation_metrics": "twipkit.analysis.metrics",
    # output
    "write_simulation": "twipkit.report.simulation",
}

__all__ = [
    "DISTURBANCE_NAMES",
    "INPUT_NAMES",
    "STATE_NAMES",
    "ConfigError",
    "Controller",
    "ControllerUnits",
    "DesignError",
    "DiscretePID",
    "GainSchedule",
    "LinearModel",
    "LinearPlant",
    "MotorParams",
    "PIDBalanceController",
    "PIDGains",
    "ParameterError",
    "Plant",
    "QParamController",
    "QParamDesign",
    "RobotParams",
    "Scenario",
    "ScheduledController",
    "SecondOrderSpec",
    "SimResult",
    "SimulationError",
    "SpeedLoop",
    "StateFeedbackController",
    "StateFeedbackDesign",
    "StepMetrics",
    "TwipError",
    "TwipModel",
    "TwoLevelSchedule",
    "YawLoop",
    "__version__",
    "adaptive_pd_controller",
    "adaptive_pd_gains",
    "build_controller",
    "build_estimator",
    "conventional_controller",
    "design_from_gains",
    "design_schedule",
    "design_spec",
    "discretize_zoh",
    "list_presets",
    "load_model",
    "load_params",
    "load_robot",
    "load_scenario",
    "lqr",
    "muhammad2013_schedule",
    "optimize_q",
    "pole_placement",
    "pole_placement_decoupled",
    "pole_placement_mimo",
    "qparam_design",
    "reference_gain",
    "run_scenario",
    "simulate",
    "simulation_metrics",
    "step_metrics",
    "write_simulation",
]


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'twipkit' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


# What type checkers and IDEs see; at run time __getattr__ imports these. TYPE_CHECKING is set
# here rather than imported from typing, so that `import twipkit` does not load typing.
TYPE_CHECKING = False
if TYPE_CHECKING:
    from twipkit.analysis.metrics import StepMetrics, simulation_metrics, step_metrics
    from twipkit.config.assembly import run_scenario
    from twipkit.control.base import Controller
    from twipkit.control.factory import build_controller, build_estimator
    from twipkit.control.pid import (
        ControllerUnits,
        DiscretePID,
        PIDBalanceController,
        PIDGains,
        SpeedLoop,
        TwoLevelSchedule,
        YawLoop,
        adaptive_pd_controller,
        adaptive_pd_gains,
    )
    from twipkit.control.scheduled import (
        GainSchedule,
        ScheduledController,
        conventional_controller,
        design_schedule,
        muhammad2013_schedule,
    )
    from twipkit.control.specs import SecondOrderSpec, design_spec
    from twipkit.control.state_feedback import (
        StateFeedbackController,
        StateFeedbackDesign,
        design_from_gains,
        lqr,
        pole_placement,
        pole_placement_decoupled,
        pole_placement_mimo,
        reference_gain,
    )
    from twipkit.control.youla import QParamController, QParamDesign, optimize_q, qparam_design
    from twipkit.model.dynamics import LinearPlant, TwipModel, load_model, load_robot
    from twipkit.model.linear import LinearModel, discretize_zoh
    from twipkit.model.plant import Plant
    from twipkit.params import MotorParams, RobotParams, list_presets, load_params
    from twipkit.report.simulation import write_simulation
    from twipkit.sim.engine import simulate
    from twipkit.sim.result import SimResult
    from twipkit.sim.scenario import Scenario, load_scenario
