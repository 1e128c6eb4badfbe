"""The robot model: symbolic derivation, generated numeric code, linearisation."""

from twipkit.model.dynamics import (
    LinearPlant,
    TwipModel,
    load_model,
    load_robot,
    parse_operating_point,
)
from twipkit.model.linear import LinearModel, RankReport, discretize_zoh
from twipkit.model.plant import OperatingPoint, Plant, RobotSource

__all__ = ["LinearModel", "LinearPlant", "OperatingPoint", "Plant", "RankReport", "RobotSource",
           "TwipModel", "discretize_zoh", "load_model", "load_robot",
           "parse_operating_point"]
