"""Domain exceptions.

Every failure that a user can fix (a bad map, a bad setting) derives from
:class:`GvgrasterError`; the command line turns these into one line on stderr
and exit code 2. Bad arguments to library functions raise the built-ins
(``ValueError``, ``TypeError``) as usual; a bad setting raises
:class:`SettingError`, which is a ``ValueError`` too.

A message that tells the user to change a parameter names it by a
:class:`Param` among its parts: ``str()`` writes it as Python's keyword
(``robots=9``), and :meth:`GvgrasterError.worded` as the caller wants (the
command line: as its flag with the value).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

__all__ = [
    "Param",
    "GvgrasterError",
    "SettingError",
    "MapError",
    "NoGVGError",
    "DensityError",
    "BalanceError",
    "OutputError",
    "SchedulerError",
    "GvgrasterWarning",
]


@dataclass(frozen=True)
class Param:
    """A parameter named in a message: ``name=value``, or the name alone when
    ``value`` is ``...``. ``setting`` is the setting it stands for where that
    has another name (``extract_gvg``'s ``criterion`` is the setting ``gvg``)."""

    name: str
    value: object = ...
    setting: str | None = None

    def __str__(self) -> str:
        return self.name if self.value is ... else f"{self.name}={self.value}"


class _Worded:
    """A message of text and :class:`Param` parts."""

    def __init__(self, *parts):
        self.parts = parts
        super().__init__("".join(map(str, parts)))

    def worded(self, word: Callable[[Param], str]) -> str:
        """The message with every parameter written by ``word``."""
        return "".join(word(part) if isinstance(part, Param) else str(part) for part in self.parts)


class GvgrasterError(_Worded, Exception):
    """Base class of the errors that a user can fix."""


class SettingError(GvgrasterError, ValueError):
    """A setting's value is wrong."""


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


class SchedulerError(GvgrasterError):
    """A sweep's Dask scheduler address is malformed or does not answer."""


class GvgrasterWarning(_Worded, UserWarning):
    """Something the user should know of that did not stop the run: a map
    read with a repair, components left without a robot (the command line
    prints it as one ``gvgraster: warning:`` line on stderr)."""
