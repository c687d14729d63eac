"""Reading validated TOML: every value is checked for type, shape and range, unknown keys are
rejected, and every error names the file, the key path and what is allowed.

The parameter sets in ``forcer/data`` and the run files are read through :class:`TomlTable`,
so they all report errors the same way.

The configuration schema: a section is a frozen dataclass whose fields are declared with
:func:`setting` (default, unit, allowed range or choices, a one-line description) or are
sections themselves (a sub-table of the same name). :func:`load_section` builds a section
from a table, every key checked; :func:`describe` lists a section's keys for the docs;
:func:`parse_override` and :func:`apply_overrides` read ``--set key.path=value`` items into
a table's values before it is loaded.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

import numpy as np

from forcer.errors import ConfigError, SetError

__all__ = [
    "REQUIRED",
    "Setting",
    "TomlTable",
    "apply_overrides",
    "context",
    "describe",
    "keys_table",
    "load_section",
    "load_toml",
    "parse_override",
    "setting",
]


def load_toml(path: str | Path) -> TomlTable:
    """Read a TOML file into a :class:`TomlTable` (raises ConfigError if unreadable)."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(
            f"{path}: arrays or tables nested too deeply to read; allowed: a "
            "few levels, as the schema has"
        ) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start}); TOML files are UTF-8"
        ) from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        raise ConfigError(f"{path}: cannot be read: {exc}") from None
    return TomlTable(data, str(path), "")


class TomlTable:
    """A TOML table that hands out checked values and remembers which keys were read.

    Call :meth:`finish` after reading to reject keys the schema does not know.

    ``set_by`` maps key paths to the ``--set`` items that gave their values (the overrides
    applied to the file's values): an error about such a key names the item, not the file.
    """

    def __init__(
        self, data: dict[str, Any], file: str, path: str, set_by: dict[str, str] | None = None
    ) -> None:
        self._data = data
        self._file = file
        self._path = path
        self._set_by = {} if set_by is None else set_by
        self._used: set[str] = set()

    # -- helpers -------------------------------------------------------------------------
    @property
    def file(self) -> str:
        """The file this table was read from."""
        return self._file

    @property
    def raw(self) -> dict:
        """The parsed values, unchecked (to apply overrides before validation)."""
        return self._data

    def has(self, key: str) -> bool:
        """Whether the key is present."""
        return key in self._data

    def rest(self) -> dict:
        """The keys not read yet, with their raw values; they count as read from now on."""
        items = {k: v for k, v in self._data.items() if k not in self._used}
        self._used.update(items)
        return items

    def _key(self, key: str) -> str:
        if not key:
            return self._path
        return f"{self._path}.{key}" if self._path else key

    def _set_item(self, path: str) -> str | None:
        """The ``--set`` item that gave the value at ``path``, one under it (``path`` a table)
        or one above it (``path`` inside a list or table the item gave); None: the file's."""
        for key, item in self._set_by.items():
            if key == path or path.startswith((f"{key}.", f"{key}[")) or key.startswith(f"{path}."):
                return item
        return None

    def error(self, key: str, message: str, also: tuple[str, ...] = ()) -> ConfigError:
        """A ConfigError naming the key path (``key`` "" : this table) and where its value
        came from: the ``--set`` item that gave it, else the file. ``also``: other keys of
        this table that share the blame (a conflict between keys): a ``--set`` of one of them
        is named if the key's own value is the file's."""
        path = self._key(key)
        item = next(filter(None, (self._set_item(self._key(k)) for k in (key, *also))), None)
        if item is not None:
            return SetError(item, f"{path}: {message}")
        return ConfigError(f"{self._file}: {path}: {message}")

    def _get(self, key: str, default: Any) -> Any:
        self._used.add(key)
        if key not in self._data:
            if default is _REQUIRED:
                raise self.error(key, "missing (required)")
            return default
        return self._data[key]

    # -- scalar values -------------------------------------------------------------------
    def string(self, key: str, default: Any = None) -> str:
        """A string value (required unless a default is given)."""
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {value!r}")
        return value

    def boolean(self, key: str, default: bool | None = None) -> bool:
        """true or false (required unless a default is given)."""
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {value!r}")
        return value

    def number(
        self,
        key: str,
        *,
        low: float = -math.inf,
        high: float = math.inf,
        low_open: bool = False,
        default: Any = None,
    ) -> float:
        """A finite real number in [low, high] ((low, high] when ``low_open``)."""
        value = self._get(key, _REQUIRED if default is None else default)
        return self._check_number(key, value, low, high, low_open)

    def integer(self, key: str, *, low: int, high: int, default: Any = None) -> int:
        """An integer in [low, high]."""
        value = self._get(key, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, got {value!r}")
        if not low <= value <= high:
            raise self.error(key, f"{value} is out of range; allowed {low} to {high}")
        return value

    def vector(
        self,
        key: str,
        length: int,
        *,
        low: float = -math.inf,
        high: float = math.inf,
        low_open: bool = False,
        default: Any = None,
    ) -> np.ndarray:
        """A list of ``length`` finite numbers, each in [low, high] (required unless a
        default is given)."""
        if default is not None and key not in self._data:
            self._used.add(key)
            return np.array(default, dtype=float)
        value = self._get(key, _REQUIRED)
        if not isinstance(value, list) or len(value) != length:
            raise self.error(key, f"must be a list of {length} numbers, got {value!r}")
        out = [
            self._check_number(f"{key}[{i}]", v, low, high, low_open) for i, v in enumerate(value)
        ]
        return np.array(out, dtype=float)

    def numbers(
        self,
        key: str,
        max_length: int,
        *,
        low: float = -math.inf,
        high: float = math.inf,
        default: Any = None,
    ) -> tuple[float, ...]:
        """A list of at most ``max_length`` finite numbers, each in [low, high] (required
        unless a default is given)."""
        value = self._get(key, _REQUIRED if default is None else list(default))
        if not isinstance(value, (list, tuple)) or len(value) > max_length:
            raise self.error(key, f"must be a list of at most {max_length} numbers, got {value!r}")
        return tuple(
            self._check_number(f"{key}[{i}]", v, low, high, False) for i, v in enumerate(value)
        )

    def matrix(self, key: str, rows: int, cols: int, **limits: Any) -> np.ndarray:
        """A list of ``rows`` lists of ``cols`` numbers."""
        value = self._get(key, _REQUIRED)
        if not isinstance(value, list) or len(value) != rows:
            raise self.error(key, f"must be a list of {rows} lists of {cols} numbers")
        sub = TomlTable(
            {str(i): row for i, row in enumerate(value)}, self._file, self._path, self._set_by
        )
        return np.array([sub.vector(str(i), cols, **limits) for i in range(rows)])

    def _check_number(self, key: str, value: Any, low: float, high: float, low_open: bool) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be a number, got {value!r}")
        allowed = f"allowed {'(' if low_open else '['}{low:g}, {high:g}]"
        try:
            value = float(value)
        except OverflowError:  # an integer beyond any float (TOML's have no limit)
            raise self.error(
                key, f"an integer of {len(str(abs(value)))} digits is out of range; {allowed}"
            ) from None
        if not math.isfinite(value):
            raise self.error(key, f"must be finite, got {value}; {allowed}")
        below = value <= low if low_open else value < low
        if below or value > high:
            raise self.error(key, f"{value:g} is out of range; {allowed}")
        return value

    # -- nested tables -------------------------------------------------------------------
    def table(self, key: str, optional: bool = False) -> TomlTable:
        """A sub-table; with ``optional`` an empty one when the key is absent."""
        if optional and key not in self._data:
            self._used.add(key)
            return TomlTable({}, self._file, self._key(key), self._set_by)
        value = self._get(key, _REQUIRED)
        if not isinstance(value, dict):
            raise self.error(key, "must be a table")
        return TomlTable(value, self._file, self._key(key), self._set_by)

    def tables(self, key: str, count: int | None = None, optional: bool = False) -> list[TomlTable]:
        """An array of ``[[key]]`` tables: exactly ``count`` of them, or any number when
        ``count`` is None; with ``optional`` none when the key is absent."""
        value = self._get(key, [] if optional else _REQUIRED)
        wanted = "" if count is None else f"{count} "
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(key, f"must be {wanted}[[{key}]] tables")
        if count is not None and len(value) != count:
            raise self.error(key, f"has {len(value)} entries; exactly {count} are needed")
        return [
            TomlTable(v, self._file, f"{self._key(key)}[{i}]", self._set_by)
            for i, v in enumerate(value)
        ]

    def finish(self, allowed: Iterable[str] | None = None) -> None:
        """Reject every key that was not read (``allowed``: the keys to list as allowed;
        default: those read)."""
        unknown = sorted(set(self._data) - self._used)
        if unknown:
            known = ", ".join(sorted(self._used if allowed is None else allowed))
            raise self.error(unknown[0], f"unknown key; allowed keys here: {known}")


_REQUIRED = object()


# -- the configuration schema ----------------------------------------------------------------

REQUIRED: Any = MISSING
"""A setting's default when the key must be given."""

Choices = tuple[str, ...] | Callable[[], Iterable[str]]


@dataclass(frozen=True)
class Setting:
    """What one key of a section holds (a field's ``metadata["setting"]``).

    Attributes:
        doc: one line saying what it is.
        unit: its unit ("" for none).
        low, high: a number's (or each list entry's) allowed range, ends included unless
            ``low_open``.
        choices: the allowed strings (or a function returning them).
        or_file: with ``choices``: a .toml file is allowed too (relative to the file being
            read; held as an absolute path); the text names what the choices are.
        length: a list of exactly this many numbers; ``max_length``: of at most this many.
        read: reads the value itself, ``read(table, key)``, for a value the kinds above do
            not describe (``[[faults]]``).
        rest: a dict of this table's keys not otherwise read (a scene's parameters).
    """

    doc: str
    unit: str = ""
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    choices: Choices | None = None
    or_file: str = ""
    length: int | None = None
    max_length: int | None = None
    read: Callable[[TomlTable, str], Any] | None = None
    rest: bool = False

    def allowed(self) -> str:
        """The allowed values in words (for the docs)."""
        if self.choices is not None:
            names = ", ".join(_choices(self.choices))
            return f"{names}, or a .toml file" if self.or_file else names
        if self.rest or self.read is not None:
            return ""
        span = f"{'(' if self.low_open else '['}{_number(self.low)}, {_number(self.high)}]"
        if self.length is not None:
            return f"{self.length} values, each in {span}"
        if self.max_length is not None:
            return f"up to {self.max_length} values, each in {span}"
        return span if math.isfinite(self.low) or math.isfinite(self.high) else ""


def _number(value: float) -> str:
    return str(value) if isinstance(value, int) else f"{value:g}"


def setting(
    default: Any = REQUIRED,
    *,
    doc: str,
    unit: str = "",
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
    choices: Choices | None = None,
    or_file: str = "",
    length: int | None = None,
    max_length: int | None = None,
    read: Callable[[TomlTable, str], Any] | None = None,
) -> Any:
    """A section's field: a key with its default (:data:`REQUIRED`: none; None: absent
    unless given), unit, allowed values and description (see :class:`Setting`)."""
    spec = Setting(doc, unit, low, high, low_open, choices, or_file, length, max_length, read)
    return field(default=default, metadata={"setting": spec})


def rest_setting(*, doc: str) -> Any:
    """A section's field holding the table's keys not otherwise read, as a dict."""
    return field(default_factory=dict, metadata={"setting": Setting(doc, rest=True)})


def subsection(cls: type) -> Any:
    """A section's field holding a sub-section (the sub-table of the field's name; its
    defaults when absent)."""
    return field(default_factory=cls)


def context(default: Any = None) -> Any:
    """A section's field that is not read from the table: the loader's caller passes it (the
    file a run came from, the ``--set`` items)."""
    return field(default=default, metadata={"context": True}, compare=False)


S = TypeVar("S")


def load_section(cls: type[S], table: TomlTable, *, finish: bool = True, **given: Any) -> S:
    """Build the section ``cls`` from ``table``: each setting read and checked as its
    :class:`Setting` says, each sub-section from its sub-table, then the section's
    ``resolve(table)`` if it has one (rules across keys, values that depend on other keys;
    it returns the section to use), then, with ``finish``, every other key refused.
    ``given``: the values of the :func:`context` fields."""
    hints = get_type_hints(cls)
    values: dict[str, Any] = {}
    for f in fields(cls):  # type: ignore[arg-type]
        if f.metadata.get("context"):
            if f.name in given:
                values[f.name] = given[f.name]
            continue
        kind, optional = _kind(hints[f.name])
        spec = f.metadata.get("setting")
        if spec is None:
            if not (isinstance(kind, type) and is_dataclass(kind)):
                raise ConfigError(
                    f"the schema's {cls.__name__}.{f.name} is neither a setting nor a section"
                )
            values[f.name] = load_section(kind, table.table(f.name, optional=True))
        else:
            values[f.name] = _read(table, f.name, spec, kind, optional, f.default)
    section = cls(**values)
    resolve = getattr(section, "resolve", None)
    if resolve is not None:
        section = resolve(table)
    if finish:
        table.finish(
            allowed=[
                f.name
                for f in fields(cls)  # type: ignore[arg-type]
                if not f.metadata.get("context")
            ]
        )
    return section


def _kind(hint: Any) -> tuple[Any, bool]:
    """(the type, whether None is allowed) of a field's type hint."""
    if get_origin(hint) in (Union, type(int | None)):
        args = [a for a in get_args(hint) if a is not type(None)]
        return (args[0] if len(args) == 1 else hint), True
    return hint, False


def _choices(choices: Choices) -> tuple[str, ...]:
    return tuple(choices) if isinstance(choices, tuple) else tuple(choices())


def _read(t: TomlTable, key: str, spec: Setting, kind: Any, optional: bool, default: Any) -> Any:
    """One setting's value from ``t`` (``default`` when absent)."""
    if spec.rest:
        return t.rest()
    if spec.read is not None:
        return spec.read(t, key)
    if not t.has(key):
        if default is MISSING:
            raise t.error(key, "missing (required)")
        return default
    if spec.choices is not None:
        value = t.string(key)
        allowed = _choices(spec.choices)
        if value in allowed:
            return value
        if not spec.or_file:
            raise t.error(key, f"{value!r} is not allowed; allowed: {', '.join(allowed)}")
        path = Path(value) if Path(value).is_absolute() else Path(t.file).parent / value
        if path.suffix != ".toml" or not path.is_file():
            raise t.error(
                key,
                f"{value!r} is neither a {spec.or_file} ({', '.join(allowed)}) nor a .toml file",
            )
        return str(path)
    number = {"low": spec.low, "high": spec.high}
    if spec.length is not None:
        return tuple(t.vector(key, spec.length, low_open=spec.low_open, **number).tolist())
    if spec.max_length is not None:
        return t.numbers(key, spec.max_length, **number)
    if kind is bool:
        return t.boolean(key)
    if kind is int:
        return t.integer(key, low=int(spec.low), high=int(spec.high))
    if kind is float:
        return t.number(key, low_open=spec.low_open, **number)
    return t.string(key)


def describe(cls: type, prefix: str = "") -> Iterator[tuple[str, Setting, Any]]:
    """Every key of the section ``cls`` and its sub-sections: (key path, Setting, default;
    :data:`REQUIRED` for none); a :func:`rest_setting` is the key ``<name>``."""
    hints = get_type_hints(cls)
    for f in fields(cls):
        if f.metadata.get("context"):
            continue
        spec = f.metadata.get("setting")
        if spec is None:
            yield from describe(_kind(hints[f.name])[0], f"{prefix}{f.name}.")
        else:
            default = f.default if f.default_factory is MISSING else f.default_factory()
            yield f"{prefix}{'<name>' if spec.rest else f.name}", spec, default


def keys_table(cls: type, prefix: str = "") -> str:
    """The keys of the section ``cls`` as a Markdown table: key path (after ``prefix``), unit,
    default, allowed values, what it is."""
    lines = ["| key | unit | default | allowed | what it is |", "|---|---|---|---|---|"]
    for key, spec, default in describe(cls, prefix):
        shown = (
            "required"
            if default is REQUIRED
            else "-"
            if default is None or spec.rest
            else _shown(default)
        )
        cells = (f"`{key}`", spec.unit, shown, spec.allowed(), spec.doc)
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    return "\n".join(lines) + "\n"


def _shown(value: Any) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f'"{value}"'
    return _number(value) if isinstance(value, (int, float)) else str(value)


def parse_override(item: str) -> tuple[str, object]:
    """A ``--set`` item ``key.path=value`` -> (key path, value): the value in TOML syntax, a
    bare word a string. SetError if it has no "=", or an empty key or an empty name in the
    key path."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep:
        raise SetError(item, "expected key.path=value, e.g. duration_s=5")
    if not key:
        raise SetError(item, "the key is empty; expected key.path=value, e.g. duration_s=5")
    if not all(part.strip() for part in key.split(".")):
        raise SetError(
            item,
            f"the key {key} has an empty name between its dots; "
            "expected key.path=value, e.g. controller.K_N_per_m=500",
        )
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    except RecursionError:
        raise SetError(
            key,
            "the value is nested too deeply; allowed: a number, "
            "a string, true/false or a short list",
        ) from None
    return key, value


def apply_overrides(data: dict, overrides: Iterable[str]) -> dict[str, str]:
    """Set ``a.b.c=value`` items (:func:`parse_override`) into nested dicts; return {key path:
    the item that set it} (the last item of a key wins)."""
    set_by = {}
    for item in overrides:
        key, value = parse_override(item)
        node = data
        parts = [part.strip() for part in key.split(".")]
        for i, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise SetError(
                    item, f"{'.'.join(parts[: i + 1])} is not a table (it holds {node!r})"
                )
        node[parts[-1]] = value
        set_by[".".join(parts)] = item
    return set_by
