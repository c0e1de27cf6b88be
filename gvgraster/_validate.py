"""Input checks shared by the stages."""

import numpy as np

__all__ = ["positive_number"]


def positive_number(x, name):
    """``x`` as a float, which must be finite and positive."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number; got {x!r}") from None
    if not (np.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be finite and positive; got {x!r}")
    return x
