"""Fixtures shared by the test modules."""

import pytest

from twipkit.model import load_model


@pytest.fixture(scope="module")
def model():
    """Muhammad et al. (2013)'s robot (muhammad2013), the nonlinear model most tests run on."""
    return load_model("muhammad2013")
