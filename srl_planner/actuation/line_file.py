"""Line and load parameters from a TOML file (``srl-plan actuator --line FILE``)."""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from ..core.errors import ParameterError
from ..core.inputs import load_toml_file
from ..core.params import LineParams, LoadParams, SrlParams, check_entry
from .line_model import LoadImpedance

__all__ = ["load_line_file"]

_LOAD_KEYS = ("m3_kg", "k3_N_m", "b3_Ns_m")


def load_line_file(path: str | Path, base: SrlParams | None = None) -> tuple[LineParams, LoadImpedance]:
    """Line and load parameters from a TOML file that overrides ``base`` (``robots/`` default).

    Format::

        [line]        # any subset of the [line] keys of robots/srl_2dof.toml
        k2_N_m = 5.5e5                     # plain number, or {value = 5.5e5, source = "..."}
        [test_load]   # optional; if present, all of m3_kg, k3_N_m, b3_Ns_m
        m3_kg = 1.87
        k3_N_m = 12000.0
        b3_Ns_m = 20.0
        mass_before_load_cell_kg = 0.0     # optional

    Raises:
        ParameterError: naming the file and the key: unreadable file, unknown section or
            key, a missing load key, a non-number, a non-positive mass, stiffness or time
            constant (or another value outside its range).

    """
    base = SrlParams.default() if base is None else base
    path = Path(path)
    file = str(path)
    data = load_toml_file(path, what="line file", error_cls=ParameterError)  # a regular file of at most 1 MiB
    unknown = sorted(set(data) - {"line", "test_load"})
    if unknown:
        raise ParameterError("unknown section; allowed: line, test_load", file=file, key=unknown[0])

    def number(section: str, key: str, entry: Any) -> Any:
        if isinstance(entry, dict):
            check_entry(entry, file=file, key=f"{section}.{key}")
            return entry["value"]
        return entry

    line_table = data.get("line", {})
    if not isinstance(line_table, dict):
        raise ParameterError("expected a table", file=file, key="line")
    line_keys = [f.name for f in fields(LineParams)]
    extra = sorted(set(line_table) - set(line_keys))
    if extra:
        raise ParameterError(f"unknown key; allowed: {', '.join(line_keys)}", file=file, key=f"line.{extra[0]}")
    try:
        line = replace(base.line, **{k: number("line", k, v) for k, v in line_table.items()})
    except ParameterError as exc:
        if exc.file is not None:  # named already (a value table's own error)
            raise
        raise ParameterError(str(exc), file=file) from None

    if "test_load" not in data:
        return line, LoadImpedance.from_params(base.test_load)
    load_table = data["test_load"]
    if not isinstance(load_table, dict):
        raise ParameterError("expected a table", file=file, key="test_load")
    allowed = (*_LOAD_KEYS, "mass_before_load_cell_kg")
    extra = sorted(set(load_table) - set(allowed))
    if extra:
        raise ParameterError(f"unknown key; allowed: {', '.join(allowed)}", file=file, key=f"test_load.{extra[0]}")
    for key in _LOAD_KEYS:
        if key not in load_table:
            raise ParameterError(
                f"missing key; a [test_load] needs {', '.join(_LOAD_KEYS)}", file=file, key=f"test_load.{key}"
            )
    values = {k: number("test_load", k, v) for k, v in load_table.items()}
    try:
        LoadParams(**{k: values[k] for k in _LOAD_KEYS})  # the parameter file's ranges for the same three values
        load = LoadImpedance(**values)
    except ParameterError as exc:
        if exc.file is not None:
            raise
        raise ParameterError(str(exc), file=file) from None
    return line, load
