"""Parameter checks shared by the perception core.

Every public function validates its parameters at the boundary and raises a
``ValueError`` that names the parameter and the range it must lie in, so a
wrong value in a params file is reported where it is read, not as a strange
result three stages later.
"""
from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np

from .cloud import Cloud


def check_cloud(cloud, name: str = "cloud") -> Cloud:
    if not isinstance(cloud, Cloud):
        raise TypeError(f"{name} must be a pr2_perception.cloud.Cloud, got {type(cloud).__name__}")
    return cloud


def check_weights(weight, name: str = "weight"):
    """The per-point weights of a cloud (how many camera points each point stands for), or None.

    A weight that is zero, negative or not finite has no meaning, and downstream it divides
    by zero or turns every centroid and histogram into NaN; refuse it where the cloud comes in.
    """
    if weight is None:
        return None
    weight = np.asarray(weight)
    bad = ~(weight > 0) | ~np.isfinite(weight)  # NaN compares false, so ~(w > 0) catches it
    if bad.any():
        first = weight[np.flatnonzero(bad)[0]]
        raise ValueError(f"{name} must be a finite number > 0 for every point; {int(bad.sum())} of "
                         f"{weight.size} are not (e.g. {float(first)})")
    return weight


def check_int(value, name: str, low: int | None = None, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ValueError(f"{name} must be an integer{_range_text(low, high)}, got {value!r}")
    value = int(value)
    if (low is not None and value < low) or (high is not None and value > high):
        raise ValueError(f"{name} must be an integer{_range_text(low, high)}, got {value}")
    return value


def check_float(
    value,
    name: str,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
) -> float:
    """A finite real in [low, high] (or (low, high] when ``low_open``)."""
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise ValueError(
            f"{name} must be a finite number{_range_text(low, high, low_open)}, got {value!r}"
        )
    value = float(value)
    too_low = low is not None and (value <= low if low_open else value < low)
    too_high = high is not None and value > high
    if too_low or too_high:
        raise ValueError(
            f"{name} must be a finite number{_range_text(low, high, low_open)}, got {value}"
        )
    return value


def check_interval(lo, hi, name: str) -> tuple[float, float]:
    lo = check_float(lo, f"{name} minimum")
    hi = check_float(hi, f"{name} maximum")
    if lo > hi:
        raise ValueError(f"{name} must satisfy minimum <= maximum, got [{lo}, {hi}]")
    return lo, hi


def _range_text(low, high, low_open: bool = False) -> str:
    if low is None and high is None:
        return ""
    if high is None:
        return f" {'>' if low_open else '>='} {low}"
    if low is None:
        return f" <= {high}"
    return f" in {'(' if low_open else '['}{low}, {high}]"
