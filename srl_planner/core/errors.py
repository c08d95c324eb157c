"""One exception tree for srl_planner.

Every error the library raises on bad input derives from :class:`SrlError` and
from the matching built-in (``ValueError`` for bad values, ``RuntimeError`` for a
solver that failed), as python-control does. Messages carry the data: which file,
which key, which value, which range, and what to do about it.
"""

from __future__ import annotations

__all__ = [
    "SrlError",
    "ParameterError",
    "TaskError",
    "InputError",
    "ReachError",
    "JointRangeError",
    "SolverError",
    "OutputError",
    "as_finite_vector",
    "finite_in_range",
]


class SrlError(Exception):
    """Base class of every error srl_planner raises on purpose."""


class ParameterError(SrlError, ValueError):
    """A physical parameter is missing or non-physical.

    Attributes:
        file: Parameter file the value came from (``None`` for values set in code).
        key: Dotted key path, e.g. ``"arm.link1_mass_kg"``.
    """

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None):
        where = ": ".join(part for part in (file, key) if part)
        super().__init__(f"{where}: {message}" if where else message)
        self.file = file
        self.key = key


class TaskError(SrlError, ValueError):
    """A task file is malformed: names the file, the key path and the allowed values."""

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None):
        where = ": ".join(part for part in (file, key) if part)
        super().__init__(f"{where}: {message}" if where else message)
        self.file = file
        self.key = key


class InputError(SrlError, ValueError):
    """A numeric argument has the wrong shape or is not finite."""


class ReachError(SrlError, ValueError):
    """A point lies outside the arm's workspace."""


class JointRangeError(SrlError, ValueError):
    """A joint angle lies outside its allowed range."""


class SolverError(SrlError, RuntimeError):
    """A numerical solver failed in a way that leaves no usable answer."""


class OutputError(SrlError, OSError):
    """An output file or folder cannot be written (a file where a folder is wanted, read-only, locked)."""


def as_finite_vector(value, name: str, size: int):
    """``value`` as a float array of shape ``(size,)``, or :class:`InputError` naming ``name``."""
    import numpy as np

    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {size} numbers, got {value!r}") from None
    if arr.shape != (size,):
        raise InputError(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def finite_in_range(name: str, value, lo: float = -float("inf"), hi: float = float("inf")) -> float:
    """``value`` as a float after checking it is a finite number in ``[lo, hi]``.

    Raises:
        InputError: not a number, not finite, or outside the range (named ``name``).
    """
    import math

    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x) or not (lo <= x <= hi):
        raise InputError(f"{name} = {value!r} is outside the allowed range [{lo:g}, {hi:g}]")
    return x
