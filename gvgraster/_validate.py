"""Input checks shared by the stages."""

import numpy as np

__all__ = ["nonnegative_number", "positive_number"]


def positive_number(x, name):
    """``x`` as a float, which must be finite and positive."""
    return _finite_number(x, name, lambda v: v > 0, "positive")


def nonnegative_number(x, name):
    """``x`` as a float, which must be finite and non-negative."""
    return _finite_number(x, name, lambda v: v >= 0, "non-negative")


def _finite_number(x, name, ok, what):
    """``x`` as a float, which must be finite and pass ``ok``; ``what`` says what ``ok`` asks."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number; got {x!r}") from None
    if not (np.isfinite(x) and ok(x)):
        raise ValueError(f"{name} must be finite and {what}; got {x!r}")
    return x
