"""Options and input checks shared by the planning commands (plan, check, view, optimise, explore)."""

from __future__ import annotations

import argparse
import math

from ..core.errors import InputError, ParameterError

__all__ = [
    "add_quiet",
    "add_knots_per_second",
    "knots_per_second",
    "planner_options",
    "load_params_arg",
    "MIN_KNOTS_PER_SECOND",
    "MAX_KNOTS_PER_SECOND",
]

MIN_KNOTS_PER_SECOND = 1.0  # [1/s] the planner's accepted range
MAX_KNOTS_PER_SECOND = 1000.0  # [1/s]


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """``-q/--quiet``: no stage lines and no progress bar on stderr."""
    parser.add_argument("-q", "--quiet", action="store_true", help="no stage lines or progress bar on stderr")


def add_knots_per_second(parser: argparse.ArgumentParser) -> None:
    """``--knots-per-second``: the planner's grid density."""
    from ..task_bounds import DEFAULT_KNOTS_PER_SECOND, MAX_INTERVALS

    parser.add_argument(
        "--knots-per-second",
        type=float,
        default=None,
        metavar="K",
        help=f"planner grid density [1/s] (default {DEFAULT_KNOTS_PER_SECOND:g}); a task may need at most"
        f" {MAX_INTERVALS} intervals: lower K to plan a longer task on a coarser grid",
    )


def knots_per_second(args: argparse.Namespace) -> float:
    """The grid density asked for (the default when not given), checked against [1, 1000] 1/s."""
    from ..task_bounds import DEFAULT_KNOTS_PER_SECOND

    value = getattr(args, "knots_per_second", None)
    if value is None:
        return DEFAULT_KNOTS_PER_SECOND
    if not (math.isfinite(value) and MIN_KNOTS_PER_SECOND <= value <= MAX_KNOTS_PER_SECOND):
        raise InputError(
            f"--knots-per-second {value!r}: must be in [{MIN_KNOTS_PER_SECOND:g}, {MAX_KNOTS_PER_SECOND:g}] 1/s"
        )
    return float(value)


def planner_options(kps: float) -> dict:
    """The pipeline's planner options with the grid density ``kps`` [1/s]."""
    from ..pipeline import DEFAULT_PLANNER_OPTIONS

    return {**DEFAULT_PLANNER_OPTIONS, "knots_per_second": kps}


def load_params_arg(path: str):
    """``--params FILE``: only a regular TOML file of at most 1 MiB, then :func:`~srl_planner.core.params.load_params`.

    Raises:
        ParameterError: naming the file (a folder, a FIFO, too large, not UTF-8, not TOML,
            nested too deeply, or a value the parameter schema refuses).
    """
    from ..core.params import load_params

    try:
        return load_params(path)
    except ParameterError as exc:
        if exc.file is None:
            raise ParameterError(str(exc), file=str(path)) from None
        raise
    except (TypeError, ValueError, AttributeError) as exc:  # a value of a type the schema does not expect
        raise ParameterError(f"invalid parameter file ({type(exc).__name__}: {exc})", file=str(path)) from None
