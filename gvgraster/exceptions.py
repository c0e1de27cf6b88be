"""Domain exceptions.

Every failure that a user can fix (a bad map, a bad setting) derives from
:class:`GvgrasterError`; the command line turns these into one line on stderr
and exit code 2. Bad arguments to library functions raise the built-ins
(``ValueError``, ``TypeError``) as usual.
"""

__all__ = [
    "GvgrasterError",
    "MapError",
    "NoGVGError",
    "DensityError",
    "BalanceError",
    "OutputError",
    "GvgrasterWarning",
]


class GvgrasterError(Exception):
    """Base class of the errors that a user can fix."""


class MapError(GvgrasterError):
    """A map file cannot be read or holds no usable free space."""


class NoGVGError(GvgrasterError):
    """The free space has no GVG under the chosen definition."""


class DensityError(GvgrasterError):
    """A density expression or image is invalid."""


class BalanceError(GvgrasterError):
    """The robots cannot be allocated to the cells as asked."""


class OutputError(GvgrasterError):
    """The output folder cannot be written as asked."""


class GvgrasterWarning(UserWarning):
    """Something the user should know of that did not stop the run: a map
    read with a repair, components left without a robot (the command line
    prints it as one ``gvgraster: warning:`` line on stderr)."""
