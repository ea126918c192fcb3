"""The goldens' tolerance, for every test that checks a simulated float against a recorded one.

A number recorded on one machine is reproduced on another CPU (or with another numpy or MuJoCo)
only to the last bits: other SIMD paths round differently (README, "Reproducibility"; measured
at most 1.6e-10 relative, while a real change of the model moves the goldens by 1.7e-5 or more).
So such a number is compared to within RTOL relative, plus ATOL absolute for values near zero,
the tolerance of tests/data/goldens.json (tests/test_digests.py). Integers, end causes, seeds
and file layouts stay exact; tests/test_float_literals.py fails on an exact `==` against a
recorded float literal.
"""

from __future__ import annotations

import math

import pytest

RTOL = 1e-7
ATOL = 1e-12


def within(actual: float, golden: float) -> bool:
    """Whether `actual` equals the recorded `golden` to the goldens' tolerance (NaN equals NaN)."""
    if math.isnan(golden) or math.isnan(actual):
        return math.isnan(golden) and math.isnan(actual)
    return abs(actual - golden) <= ATOL + RTOL * abs(golden)


def approx(golden: float):
    """The recorded `golden` for `assert x == approx(golden)`: the bound of `within`, with
    pytest's report of the difference when it fails."""
    return pytest.approx(golden, rel=0.0, abs=ATOL + RTOL * abs(golden))
