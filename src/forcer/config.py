"""Reading validated TOML: every value is checked for type, shape and range, unknown keys are
rejected, and every error names the file, the key path and what is allowed.

The parameter sets in ``forcer/data`` and, later, scenario files are read through
:class:`TomlTable`, so they all report errors the same way.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from forcer.errors import ConfigError, SetError

__all__ = ["TomlTable", "load_toml"]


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
        raise ConfigError(f"{path}: arrays or tables nested too deeply to read; allowed: a "
                          "few levels, as the schema has") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start}); TOML "
                          "files are UTF-8") from None
    except (OSError, ValueError) as exc:          # ValueError: a NUL in the path
        raise ConfigError(f"{path}: cannot be read: {exc}") from None
    return TomlTable(data, str(path), "")


class TomlTable:
    """A TOML table that hands out checked values and remembers which keys were read.

    Call :meth:`finish` after reading to reject keys the schema does not know.

    ``set_by`` maps key paths to the ``--set`` items that gave their values (the overrides
    applied to the file's values): an error about such a key names the item, not the file.
    """

    def __init__(self, data: dict[str, Any], file: str, path: str,
                 set_by: dict[str, str] | None = None) -> None:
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
            if key == path or path.startswith((f"{key}.", f"{key}[")) \
                    or key.startswith(f"{path}."):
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

    def number(self, key: str, *, low: float = -math.inf, high: float = math.inf,
               low_open: bool = False, default: Any = None) -> float:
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

    def vector(self, key: str, length: int, *, low: float = -math.inf, high: float = math.inf,
               low_open: bool = False, default: Any = None) -> np.ndarray:
        """A list of ``length`` finite numbers, each in [low, high] (required unless a
        default is given)."""
        if default is not None and key not in self._data:
            self._used.add(key)
            return np.array(default, dtype=float)
        value = self._get(key, _REQUIRED)
        if not isinstance(value, list) or len(value) != length:
            raise self.error(key, f"must be a list of {length} numbers, got {value!r}")
        out = [self._check_number(f"{key}[{i}]", v, low, high, low_open)
               for i, v in enumerate(value)]
        return np.array(out, dtype=float)

    def matrix(self, key: str, rows: int, cols: int, **limits: Any) -> np.ndarray:
        """A list of ``rows`` lists of ``cols`` numbers."""
        value = self._get(key, _REQUIRED)
        if not isinstance(value, list) or len(value) != rows:
            raise self.error(key, f"must be a list of {rows} lists of {cols} numbers")
        sub = TomlTable({str(i): row for i, row in enumerate(value)}, self._file, self._path,
                        self._set_by)
        return np.array([sub.vector(str(i), cols, **limits) for i in range(rows)])

    def _check_number(self, key: str, value: Any, low: float, high: float,
                      low_open: bool) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be a number, got {value!r}")
        allowed = f"allowed {'(' if low_open else '['}{low:g}, {high:g}]"
        try:
            value = float(value)
        except OverflowError:           # an integer beyond any float (TOML's have no limit)
            raise self.error(key, f"an integer of {len(str(abs(value)))} digits is out of "
                                  f"range; {allowed}") from None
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

    def tables(self, key: str, count: int | None = None,
               optional: bool = False) -> list[TomlTable]:
        """An array of ``[[key]]`` tables: exactly ``count`` of them, or any number when
        ``count`` is None; with ``optional`` none when the key is absent."""
        value = self._get(key, [] if optional else _REQUIRED)
        wanted = "" if count is None else f"{count} "
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(key, f"must be {wanted}[[{key}]] tables")
        if count is not None and len(value) != count:
            raise self.error(key, f"has {len(value)} entries; exactly {count} are needed")
        return [TomlTable(v, self._file, f"{self._key(key)}[{i}]", self._set_by)
                for i, v in enumerate(value)]

    def finish(self) -> None:
        """Reject every key that was not read."""
        unknown = sorted(set(self._data) - self._used)
        if unknown:
            known = ", ".join(sorted(self._used))
            raise self.error(unknown[0], f"unknown key; allowed keys here: {known}")


_REQUIRED = object()
