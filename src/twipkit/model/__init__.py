"""The robot model: symbolic derivation, generated numeric code, linearisation."""

from twipkit.model.dynamics import LinearPlant, TwipModel, load_model, parse_operating_point
from twipkit.model.linear import LinearModel, RankReport

__all__ = ["LinearModel", "LinearPlant", "RankReport", "TwipModel", "load_model",
           "parse_operating_point"]
