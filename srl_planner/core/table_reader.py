"""A strict reader of one TOML table: key paths, units, ranges and unknown keys in the messages.

:class:`TableReader` reads the keys of one table (numbers in a range with the unit the key's
name carries, strings among choices or matching a pattern, booleans, integers), remembers
which keys it read, and raises :class:`~srl_planner.core.errors.TaskError` naming the file, the
key path (``phase[2].force_N``) and the allowed values. A key the table may not hold is named
as unknown, with the closest known key when one is close (a misspelling). Pure Python.
"""

from __future__ import annotations

import difflib
import math
import re
from typing import Any

from .errors import TaskError
from .inputs import shorten

__all__ = ["TableReader", "type_name", "MAX_TEXT_CHARS"]

MAX_TEXT_CHARS = 2000  # longest string value a table may hold unless the caller says otherwise

_UNITS = {"_m": "m", "_s": "s", "_N": "N", "_kg": "kg", "_Hz": "Hz"}


def _unit(name: str) -> str:
    """The unit a key's name carries (``duration_s`` -> ``"s"``), or ``""``."""
    return next((u for suffix, u in _UNITS.items() if name.endswith(suffix)), "")


def _key_text(name: Any) -> str:
    """A key as it may appear in a one-line message (quoted and shortened unless it is a bare key)."""
    text = str(name)
    if re.fullmatch(r"[A-Za-z0-9_-]{1,64}", text):
        return text
    return '"' + shorten(text, 40) + '"'


def _show(value: Any) -> str:
    """A value as it may appear in a one-line message."""
    return shorten(repr(value), 40)


def _num(value: int | float) -> str:
    """``value`` formatted with ``:g``; integers too large for a float are shortened, not converted."""
    if isinstance(value, int) and abs(value) > 10**15:
        return shorten(str(value), 24)
    return f"{float(value):g}"


class TableReader:
    """Reads one table, tracking the key path and the keys used.

    ``known`` lists the keys the table may hold: any other key is reported at once as
    unknown, with the closest known key when one is close (a misspelling).
    """

    def __init__(self, table: Any, file: str | None, path: str, known: tuple[str, ...] = ()):
        self.file = file
        self.path = path
        if not isinstance(table, dict):
            raise self.error(f"expected a table, got {type_name(table)}")
        self.table = table
        self.used: set[str] = set()
        if known:
            for name in table:
                if name not in known:
                    raise self.error(_unknown_key_message(name, known), name)

    def key(self, name: str) -> str:
        """The key path of ``name`` in this table (``phase[2].force_N``)."""
        return f"{self.path}.{_key_text(name)}" if self.path else _key_text(name)

    def error(self, message: str, name: str | None = None) -> TaskError:
        """A :class:`TaskError` naming the file and the key path of ``name`` (or of the table)."""
        return TaskError(message, file=self.file, key=self.key(name) if name else (self.path or None))

    def get(self, name: str, required: bool):
        """The raw value of ``name`` (``None`` when absent and not ``required``), marked as read."""
        self.used.add(name)
        if name not in self.table:
            if required:
                raise self.error("missing key", name)
            return None
        return self.table[name]

    def number(
        self,
        name: str,
        lo: float,
        hi: float,
        *,
        lo_open: bool = False,
        default: float | None = None,
        required: bool = True,
    ) -> float:
        """A number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``), the key's unit in the message."""
        value = self.get(name, required and default is None)
        unit = _unit(name)
        allowed = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]{' ' + unit if unit else ''}"
        if value is None:
            return default  # type: ignore[return-value]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(f"expected a number in {allowed}, got {type_name(value)} {_show(value)}", name)
        if isinstance(value, float) and not math.isfinite(value):
            raise self.error(f"value {value!r} is not finite; allowed {allowed}", name)
        if value < lo or value > hi or (lo_open and value == lo):
            raise self.error(f"value {_num(value)} is outside the allowed range {allowed}", name)
        return float(value)

    def string(
        self,
        name: str,
        *,
        choices: tuple[str, ...] | None = None,
        pattern: str | None = None,
        default: str | None = None,
        max_chars: int = MAX_TEXT_CHARS,
    ) -> str:
        """A string, among ``choices`` or matching ``pattern``, at most ``max_chars`` long."""
        value = self.get(name, default is None)
        if value is None:
            return default  # type: ignore[return-value]
        if not isinstance(value, str):
            raise self.error(f"expected a string, got {type_name(value)} {_show(value)}", name)
        if choices is not None and value not in choices:
            close = difflib.get_close_matches(value, choices, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise self.error(f"{_show(value)} is not one of {', '.join(map(repr, choices))}{hint}", name)
        if len(value) > max_chars:
            raise self.error(f"{len(value)} characters; at most {max_chars} allowed", name)
        if pattern is not None and not re.fullmatch(pattern, value):
            raise self.error(f"{_show(value)} does not match {pattern}", name)
        return value

    def boolean(self, name: str, *, default: bool | None = None) -> bool:
        """``true`` or ``false``."""
        value = self.get(name, default is None)
        if value is None:
            return default  # type: ignore[return-value]
        if not isinstance(value, bool):
            raise self.error(f"expected true or false, got {type_name(value)} {_show(value)}", name)
        return value

    def integer(self, name: str, lo: int, hi: int, *, default: int) -> int:
        """An integer in ``[lo, hi]``."""
        value = self.get(name, False)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise self.error(f"expected an integer in [{lo}, {hi}], got {type_name(value)} {_show(value)}", name)
        return int(value)

    def forbid(self, name: str, reason: str) -> None:
        """Refuse ``name`` in this table, saying why (``reason``)."""
        if name in self.table:
            raise self.error(f"not allowed {reason}", name)
        self.used.add(name)

    def finish(self) -> None:
        """Refuse any key that was not read (the closest known key suggested)."""
        extra = [k for k in self.table if k not in self.used]
        if extra:
            raise self.error(_unknown_key_message(extra[0], tuple(sorted(self.used))), extra[0])


def _unknown_key_message(name: Any, known: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(str(name), known, n=1, cutoff=0.6)
    if close:
        return f"unknown key; did you mean {close[0]!r}?"
    return f"unknown key; allowed here: {', '.join(sorted(known))}"


def type_name(value: Any) -> str:
    """The TOML type name of ``value`` (``"integer"``, ``"table"``, ...) for messages."""
    return {bool: "boolean", int: "integer", float: "number", str: "string", list: "array", dict: "table"}.get(
        type(value), type(value).__name__
    )
