"""Every setting of a run, in one table.

:data:`SETTINGS` holds each setting's name, type, choices, default, help and
unit. The command line's flags, the keys of a config TOML file, the
keywords of :func:`gvgraster.cover` and the ``settings`` of run.json all come
from it, so that no setting is known to one of them and missing from another.
Values are layered: the defaults, then a config file, then what the caller
gives (flags or keywords).

Kinds of value
--------------
``int`` and ``float`` carry a rule (positive, or >= 0); ``choice`` is one of
``choices`` (with a ``const``, the value of its flag given alone); ``bool``;
``text`` (a density expression); ``path`` (relative to the config file's
folder when it comes from one); ``pair`` two numbers.
A default of None means "not set": the map's own value, or none.
"""

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

from gvgraster.exceptions import Param, SettingError

__all__ = ["Setting", "SETTINGS", "COMMANDS", "EXCLUSIVE", "BY_NAME", "defaults", "names", "check", "check_all",
           "merge", "read_config", "flag_word", "markdown"]

#: The commands that take settings.
COMMANDS = ("gvg", "cover", "compare")

_RULES = {  # int and float rules: the test and what it says
    ("int", "positive"): (lambda v: v > 0, "positive"),
    ("int", "nonnegative"): (lambda v: v >= 0, ">= 0"),
    ("float", "positive"): (lambda v: v > 0, "a positive finite number"),
    ("float", "nonnegative"): (lambda v: v >= 0, "a finite number >= 0"),
}


@dataclass(frozen=True)
class Setting:
    """One setting.

    Attributes
    ----------
    name : str
        The Python name; the flag is ``--`` and the name with ``-`` for ``_``.
    kind : {"int", "float", "choice", "bool", "text", "path", "pair"}
    default : object
        The default of a cover run; None means not set.
    help : str
        One sentence, without the default (added by the command line).
    unit : str
        The unit of a number ("" for none).
    choices : tuple of str
        The values of a ``choice``.
    rule : {"", "positive", "nonnegative"}
        What a number must satisfy (numbers are always finite).
    commands : tuple of str
        The commands that take it.
    gvg_default : object
        The default of ``gvgraster gvg``, where it differs (the paper's GVG).
    group : {"read", "gvg", "run", "output"}
        What it acts on; ``output`` settings change the files written, never
        the result, and are left out of run.json's settings.
    const : object
        The value of a ``choice`` whose flag is given without one (None: the
        flag needs a value).
    """

    name: str
    kind: str
    default: object
    help: str
    unit: str = ""
    choices: tuple = ()
    rule: str = ""
    commands: tuple = COMMANDS
    gvg_default: object = field(default=..., repr=False)
    group: str = "run"
    const: object = None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    def default_for(self, command: str):
        """The default under ``command``."""
        return self.default if command != "gvg" or self.gvg_default is ... else self.gvg_default

    def check(self, value, *, base: Path | None = None):
        """``value`` as this setting's type, or a ValueError naming the
        setting and what it must be. A ``path`` is taken relative to ``base``."""
        if value is None:
            return None
        kind = self.kind
        if kind == "bool":
            if not isinstance(value, bool):
                raise SettingError(Param(self.name), f" must be true or false, got {value!r}")
            return value
        if kind in ("int", "float"):
            return self._number(value)
        if kind == "pair":
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
                raise SettingError(Param(self.name), f" must be two finite numbers [x, y], got {value!r}")
            if any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in value):
                raise SettingError(Param(self.name), f" must be two finite numbers [x, y], got {value!r}")
            return tuple(float(v) for v in value)
        if isinstance(value, Path) and kind == "path":
            value = str(value)
        if not isinstance(value, str):
            raise SettingError(Param(self.name), f" must be a string, got {value!r}")
        if kind == "choice" and value not in self.choices:
            raise SettingError(Param(self.name), f" must be one of {', '.join(map(repr, self.choices))}, got {value!r}")
        if kind == "path":
            if not value.strip():
                raise SettingError(Param(self.name), " is empty; name a file or folder")
            if base is not None:
                value = str(base / value)
        return value

    def _number(self, value):
        kind = int if self.kind == "int" else float
        test, rule = _RULES.get((self.kind, self.rule), (None, "a whole number" if kind is int else "a finite number"))
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                kind is int and not float(value).is_integer()):
            raise SettingError(Param(self.name), f": {_expected(kind)}, got {value!r}")
        value = kind(value)
        if not math.isfinite(value) or (test is not None and not test(value)):
            raise SettingError(Param(self.name), f" must be {rule}, got {value!r}")
        return value

    def parse(self, text: str):
        """A value from command-line text (argparse's ``type``; a ``pair``
        parses one of its numbers)."""
        if self.kind not in ("int", "float", "pair"):
            return self.check(text)
        kind = int if self.kind == "int" else float
        try:
            value = kind(text)
        except ValueError:
            raise SettingError(Param(self.name), f": {_expected(kind)}, got {text!r}") from None
        if self.kind == "pair":
            if not math.isfinite(value):
                raise SettingError(Param(self.name), f" must be finite, got {text!r}")
            return value
        return self._number(value)


def _expected(kind):
    return "expected a whole number" if kind is int else "expected a number"


_COVER = ("cover", "compare")

#: Every setting, in the order the command line lists them.
SETTINGS = (
    # reading the map
    Setting("unknown", "choice", "blocked", "what the map's unknown pixels become", choices=("blocked", "free"),
            group="read"),
    Setting("max_pixels", "int", 100_000_000, "refuse larger images before decoding them", unit="pixels",
            rule="positive", group="read"),
    Setting("resolution", "float", None, "world units per pixel of a plain image or a MovingAI map (default 1)",
            unit="world units / pixel", rule="positive", group="read"),
    Setting("origin", "pair", None, "world position x0 y0 of the image's lower-left corner, for a plain image or "
            "a MovingAI map (default 0 0)", unit="world units", group="read"),
    # the GVG and its cells
    Setting("gvg", "choice", "auto", "GVG criterion: strict = the paper's (equidistant to two distinct "
            "obstacles); auto = also the ridges between parts of one obstacle whose nearest points lie apart "
            "along its boundary", choices=("auto", "strict"), gvg_default="strict", group="gvg"),
    Setting("min_obstacle_area", "float", 0.05, "remove obstacles smaller than this", unit="world units^2",
            rule="nonnegative", gvg_default=0.0, group="gvg"),
    Setting("spur_length", "float", 1.0, "under gvg auto, prune leaf edges shorter than this",
            unit="world units", rule="nonnegative", group="gvg"),
    Setting("robot_radius", "float", 0.15, "the robots' radius: their centres stand and move only where the "
            "clearance is at least this (the C-space), which the route graph's edges keep to; under gvg auto, also "
            "cut leaf edges back to where they are this wide and prune those narrower", unit="world units",
            rule="nonnegative", gvg_default=0.0, group="gvg"),
    Setting("component", "choice", "largest", "free components covered: the largest, or all of them with the "
            "robots split by mass and never passed between components", choices=("largest", "all"),
            commands=_COVER, group="gvg"),
    # the run
    Setting("robots", "int", 20, "number of robots", rule="positive", commands=_COVER),
    Setting("density", "text", None, "density phi in world x, y, e.g. '1e-8*((x-186)**2+(y-86)**2)' "
            "(default uniform)", commands=_COVER),
    Setting("density_image", "path", None, "grey image of the map's size: phi = value / max value",
            commands=_COVER),
    Setting("start", "path", None, "CSV of initial robot positions x,y in world units (default: uniformly "
            "random free pixels)", commands=_COVER),
    Setting("seed", "int", 0, "seed of every random choice", rule="nonnegative", commands=_COVER),
    Setting("merge", "bool", True, "merge the cells whose share of the robots is below one (without, fewer "
            "robots than cells is an error)", commands=_COVER),
    Setting("method", "choice", "ideal", "balancing: paper = Algorithms 1 and 2; ideal = then relay robots to "
            "the ideal configuration", choices=("paper", "ideal"), commands=_COVER),
    Setting("rounds", "int", 80, "rounds of Algorithm 2 before it runs on until balanced", rule="positive",
            commands=_COVER),
    Setting("law", "choice", "voronoi", "controller in each cell: voronoi = geodesic Lloyd inside the cell; "
            "centroid = Eq. (5), a pull to each region's mass centre along the edge; rewritten = the paper's "
            "rewritten form, whose cost H can rise", choices=("voronoi", "centroid", "rewritten"),
            commands=_COVER),
    Setting("polish", "bool", True, "after the cells' coverage, geodesic Lloyd over all covered pixels, robots "
            "free to change cells (the paper's method has none)", commands=_COVER),
    Setting("coarse", "bool", True, "on maps of more than 2^18 covered pixels, start every geodesic Lloyd (law "
            "voronoi, the polish) on a coarse graph of pixel blocks: faster, its final J a little higher or "
            "lower; without, every step is on the pixels", commands=_COVER),
    Setting("steps", "int", 400, "most coverage steps", rule="positive", commands=_COVER),
    Setting("gain", "float", 0.1, "controller gain k_g (the paper's 0.1)", rule="positive", commands=_COVER),
    Setting("dt", "float", 1.0, "time step of the controller, and the longest time between two rows of a moving "
            "robot in trajectory.csv", rule="positive", commands=_COVER),
    Setting("max_speed", "float", 0.26, "the robots' top speed: no move in trajectory.csv is longer than "
            "max_speed * dt", unit="world units / unit time", rule="positive", commands=_COVER),
    Setting("motion", "choice", "plan", "what the robots drive: plan = the stages plan the final configuration, "
            "then every robot drives once to its goal along a shortest path, goals matched by least total length "
            "(ours); phases = every stage is driven as computed: the transfers along the GVG, then every step of "
            "the coverage and the polish (the paper's)", choices=("plan", "phases"), commands=_COVER),
    # what is written
    Setting("out", "path", None, "output folder (default gvgraster-out/<map stem>/, for compare "
            "gvgraster-out/<map stem>-compare/)", group="output"),
    Setting("figures", "bool", True, "write the figures", group="output"),
    Setting("animate", "choice", "off", "animate the robots over every phase: gif = coverage.gif, mp4 = "
            "coverage.mp4 (needs the imageio-ffmpeg package); the flag alone means gif (after the map, "
            "or followed by a value)",
            choices=("off", "gif", "mp4"), const="gif", commands=("cover",), group="output"),
    Setting("trajectory", "choice", "csv", "how the rows of what the robots drive are written: csv = "
            "trajectory.csv (six decimals); parquet = trajectory.parquet (the same columns, exact values; a "
            "third the size, for large runs)", choices=("csv", "parquet"), commands=("cover",), group="output"),
)

#: Every setting by its name.
BY_NAME = {s.name: s for s in SETTINGS}

#: Settings of which at most one may be given (the later layer wins).
EXCLUSIVE = (("density", "density_image"),)


def names(command: str = "cover", *, groups=("read", "gvg", "run", "output")) -> list[str]:
    """The names of the settings of ``command`` in ``groups``, in table order."""
    return [s.name for s in SETTINGS if command in s.commands and s.group in groups]


def defaults(command: str = "cover") -> dict:
    """Every setting of ``command`` at its default."""
    return {s.name: s.default_for(command) for s in SETTINGS if command in s.commands}


def check(name: str, value, *, command: str = "cover", base: Path | None = None):
    """One value, checked; a TypeError if ``name`` is no setting of
    ``command`` (with the nearest name), a ValueError if the value is bad."""
    setting = BY_NAME.get(name)
    if setting is None or command not in setting.commands:
        known = names(command)
        near = difflib.get_close_matches(name, known, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else f"; known: {', '.join(known)}"
        raise TypeError(f"unknown setting {name!r}{hint}")
    return setting.check(value, base=base)


def check_all(values: dict, *, command: str = "cover", base: Path | None = None) -> dict:
    """Every value of ``values`` checked (see :func:`check`), and no two of
    one :data:`EXCLUSIVE` group set."""
    out = {name: check(name, value, command=command, base=base) for name, value in values.items()}
    for group in EXCLUSIVE:
        given = [n for n in group if out.get(n) is not None]
        if len(given) > 1:
            raise SettingError("give ", Param(given[0]), " or ", Param(given[1]), ", not both")
    return out


def merge(command: str, *layers: dict) -> dict:
    """The defaults of ``command`` overlaid by each layer in turn (checked
    values; None means not given). A layer that sets one setting of an
    :data:`EXCLUSIVE` group clears the others."""
    out = defaults(command)
    for layer in layers:
        given = {k: v for k, v in layer.items() if v is not None}
        for group in EXCLUSIVE:
            if any(n in given for n in group):
                out.update(dict.fromkeys(group))
        out.update(given)
    return out


def read_config(path, *, command: str = "cover") -> dict:
    """The settings of a TOML file, checked; its paths are relative to its
    folder. Keys may use ``-`` or ``_``. A bad file is a ValueError that
    names it."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SettingError("cannot read ", Param("config", path), f": {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SettingError(Param("config", path), f" is not valid TOML: {exc}") from None
    # a cover config also serves compare, which sets method, law and polish per method
    table = "cover" if command == "compare" else command
    try:
        return check_all({key.replace("-", "_"): value for key, value in data.items()}, command=table,
                         base=path.parent)
    except (TypeError, ValueError) as exc:
        raise SettingError(Param("config", path), f": {exc}") from None


def flag_word(param: Param, flags: dict[str, str] | None = None) -> str:
    """A parameter of a message as the command line names it: the flag of
    the setting it stands for, with its value (``--robots 9``; ``--merge``
    for True, ``--no-merge`` for False), from :data:`SETTINGS` or ``flags``
    (name -> flag, for a command's arguments that are no settings); as the
    library names it where neither has it."""
    name = param.setting or param.name
    flag = BY_NAME[name].flag if name in BY_NAME else (flags or {}).get(name)
    if flag is None:
        return str(param)
    if param.value is ... or param.value is True:
        return flag
    if param.value is False:
        return "--no-" + flag[2:]
    return f"{flag} {param.value}"


def markdown() -> str:
    """The table as Markdown, for the README (which a test keeps equal); a
    bool setting shows both its flags."""
    rows = ["| setting (flag) | type | default (`gvg`'s) | unit | commands | what it does |",
            "|---|---|---|---|---|---|"]
    for s in SETTINGS:
        kind = " \\| ".join(s.choices) if s.kind == "choice" else s.kind
        default = "—" if s.default is None else f"`{s.default}`"
        if s.gvg_default is not ...:
            default += f" (`{s.gvg_default}`)"
        flag = f"--[no-]{s.flag[2:]}" if s.kind == "bool" else s.flag
        if s.const is not None:
            flag += f" [{s.const}]"
        rows.append(f"| `{s.name}` (`{flag}`) | {kind} | {default} | {s.unit} | {', '.join(s.commands)} | "
                    f"{s.help} |")
    return "\n".join(rows) + "\n"
