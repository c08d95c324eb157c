"""What ``srl-plan plan`` writes: the plan document (``plan.json``, ``--json``) and the run's files.

:func:`plan_document` extends :meth:`~srl_planner.pipeline.PlanResult.to_json` into the
document a reader can use on its own:

* ``version``: the srl-planner version that made it; ``params``: the design, every
  value with its unit-carrying key and its provenance source; ``planner``: the grid;
* ``peaks.line_pressure_Pa`` and ``peaks.clutch_torque_Nm`` by line name
  (``shoulder+``, ``shoulder-``, ``elbow+``, ``elbow-``) instead of lists of four;
* every ``limits`` and ``violations`` entry with its ``unit``;
* every time (keys ending in ``time_s``) rounded to the microsecond, i.e. to the knot
  (``7.28``, not ``7.279999999999889``).

:func:`write_plan_outputs` writes ``plan.json``, ``trajectory.csv`` and the report's
plots and scene through a :class:`~srl_planner.report.outputs.OutputDir` (atomic files, no
symlink followed, stale outputs removed, one writer at a time).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from .outputs import OutputDir, package_version
from .trajectory_csv import trajectory_csv

__all__ = ["plan_document", "params_document", "write_plan_outputs", "round_times", "TIME_DECIMALS"]

TIME_DECIMALS = 6  # times in the document are rounded to 1 µs (knots are >= 1 ms apart)
_SECTIONS = ("arm", "limits", "mount", "hydraulics", "line", "test_load")


def params_document(params) -> dict[str, Any]:
    """The design ``params`` (:class:`~srl_planner.core.params.SrlParams`) as ``{section: {key: {value, source}}}``."""
    doc: dict[str, Any] = {"source_file": params.source_file}
    for section in _SECTIONS:
        values = dataclasses.asdict(getattr(params, section))
        entries = {}
        for key, value in values.items():
            prov = params.provenance.get(f"{section}.{key}")
            entries[key] = {"value": value, "source": None if prov is None else prov.source}
        doc[section] = entries
    return doc


def round_times(node: Any, key: str = "") -> Any:
    """``node`` (JSON-ready) with every float under a key ending in ``time_s`` rounded to ``TIME_DECIMALS``.

    The values of a list or a dict under such a key are times too (``"rise_time_s": {"open_loop": 0.052}``).
    """
    time_key = key.endswith("time_s")
    if isinstance(node, dict):
        return {k: round_times(v, key if time_key else str(k)) for k, v in node.items()}
    if isinstance(node, list | tuple):
        return [round_times(v, key) for v in node]
    if isinstance(node, float) and key.endswith("time_s"):
        return round(node, TIME_DECIMALS)
    return node


def _line_name(where: str) -> str:
    """``"shoulder+ cylinder"`` -> ``"shoulder+"``."""
    return where.split()[0] if where else where


def plan_document(result, *, knots_per_second: float | None = None, intervals: int | None = None) -> dict:
    """The plan document of ``result`` (a :class:`~srl_planner.pipeline.PlanResult`); see the module docstring."""
    from ..core.limits import Limit

    doc = result.to_json()
    peaks = doc.get("peaks", {})
    for limit, key in ((Limit.LINE_PRESSURE, "line_pressure_Pa"), (Limit.CLUTCH_TORQUE, "clutch_torque_Nm")):
        named = {_line_name(p.where): float(p.peak) for p in result.peaks if p.limit is limit}
        if named or key in peaks:
            peaks[key] = named
    units = {(p.limit.value, p.where): p.unit for p in result.peaks}
    for entry in doc.get("limits", []):
        entry.setdefault("unit", units.get((entry["limit"], entry["where"]), ""))
    for entry, violation in zip(doc.get("violations", []), result.verdict.violations, strict=False):
        entry.setdefault("unit", violation.unit)
    params = result.wearer.arm.params
    head = {
        "task": doc.pop("task"),
        "file": result.task.file,
        "version": package_version(),
    }
    doc = {**head, **doc}
    doc["planner"] = {"knots_per_second": knots_per_second, "intervals": intervals}
    doc["params"] = params_document(params)
    return round_times(doc)


def write_plan_outputs(
    result,
    out: OutputDir,
    *,
    scene: bool = True,
    knots_per_second: float | None = None,
    intervals: int | None = None,
) -> dict[str, Path]:
    """Write the run's files into ``out`` (a prepared :class:`OutputDir`); returns the paths by role.

    ``plan.json`` (:func:`plan_document`), ``trajectory.csv`` and ``joint_motion.png`` (when
    there is a trajectory, relaxed or not), and the report's plots and ``scene.html``
    (:func:`~srl_planner.report.writing.report_drawings`), drawn side by side into the private
    staging folder (:func:`~srl_planner.report.writing.draw_side_by_side`).
    """
    from .writing import draw_side_by_side, report_drawings

    drawings = report_drawings(result, scene=scene)
    if result.trajectory is not None:
        from .motion_plot import plot_joint_motion

        drawings.append(("joint_motion", "joint_motion.png", lambda path: plot_joint_motion(result, path)))
    with out.writing() as staging:
        for role, name, _ in drawings:
            staging.path(role, name)  # recorded (and checked) before any is drawn
        draw_side_by_side(drawings, staging.folder)
        document = plan_document(result, knots_per_second=knots_per_second, intervals=intervals)
        staging.write("json", "plan.json", json.dumps(document, indent=2) + "\n")
        if result.trajectory is not None:
            staging.write("trajectory", "trajectory.csv", trajectory_csv(result.trajectory, result.allocation))
    return dict(out.written)
