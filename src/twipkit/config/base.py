"""The base of every table of the files: unknown keys refused, values never coerced."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

__all__ = ["Table"]


class Table(BaseModel):
    """A TOML table: every key declared (``extra = "forbid"``), no type coercion (a string
    is never read as a number), immutable once read."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True,
                              populate_by_name=True, use_attribute_docstrings=True)
