"""Writing a plan's report folder: ``plan.json``, the plots and the 3-D scene.

The figures and the scene are independent files, drawn side by side (:func:`draw_side_by_side`):
in two groups, one in this process and one in a forked child (:func:`~srl_planner.core.forked.fork_map`,
in-process where forking is not possible or ``$SRL_WORKERS`` is 1), each file written whole by its
own drawing code either way.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from .plots import plot_contact_force, plot_joint_torques, plot_wearer_load

if TYPE_CHECKING:
    from ..pipeline import PlanResult

__all__ = ["write_report", "report_drawings", "draw_side_by_side", "draw_in_place", "limit_names", "Drawing"]

Drawing = tuple[str, str, Callable[[Path], object]]
"""``(role, file name, draw(path))``: one file of a report, drawn to ``path``."""

# [s] each drawing's share of the panel hold's report (cProfile of `srl-plan plan --out`, one process): the
# groups are filled longest first, each drawing into the group with less so far.
_COST_S = {
    "scene": 2.5, "joint_torques": 1.6, "allocation": 1.2, "tracking": 0.9, "joint_motion": 0.9,
    "wearer_load": 0.7, "contact_force": 0.5,
}  # fmt: skip


def report_drawings(result: PlanResult, *, scene: bool = True) -> list[Drawing]:
    """The plots (and ``scene.html``) of ``result``'s report, not drawn yet."""
    drawings: list[Drawing] = []
    if result.trajectory is not None:
        drawings.append(("joint_torques", "joint_torques.png", lambda p: plot_joint_torques(result, p)))
        drawings.append(("contact_force", "contact_force.png", lambda p: plot_contact_force(result, p)))
        if result.allocation is not None:

            def allocation(path: Path) -> object:
                from .actuation_plots import plot_allocation

                return plot_allocation(result.allocation, result.trajectory.t, path)

            drawings.append(("allocation", "allocation.png", allocation))
        if scene:

            def scene_html(path: Path) -> object:
                from ..viz import export_html

                return export_html(result, path)

            drawings.append(("scene", "scene.html", scene_html))
    if result.wearer_load is not None:
        drawings.append(("wearer_load", "wearer_load.png", lambda p: plot_wearer_load(result.wearer_load, p)))
    if result.tracking is not None:

        def tracking(path: Path) -> object:
            from .tracking_plot import plot_force_tracking

            return plot_force_tracking(result.tracking, path)

        drawings.append(("tracking", "tracking.png", tracking))
    return drawings


def draw_side_by_side(drawings: list[Drawing], folder: str | Path) -> dict[str, Path]:
    """Draw every file of ``drawings`` into ``folder``, two groups side by side; the paths by role, in order.

    A drawing that raises raises here (the other group's files may be written already).

    Raises:
        OutputError: a drawing wrote no file.
    """
    from ..core.errors import OutputError
    from ..core.forked import fork_map

    folder = Path(folder)
    groups: list[list[Drawing]] = [[], []]
    load = [0.0, 0.0]
    for drawing in sorted(drawings, key=lambda d: -_COST_S.get(d[0], 1.0)):
        i = 0 if load[0] <= load[1] else 1
        groups[i].append(drawing)
        load[i] += _COST_S.get(drawing[0], 1.0)

    def draw(group: list[Drawing]) -> dict[str, Path]:
        for _, name, produce in group:
            produce(folder / name)
        return {role: folder / name for role, name, _ in group}

    drawn: dict[str, Path] = {}
    for part in fork_map(draw, [g for g in groups if g]):
        drawn.update(part)
    for path in drawn.values():
        if not path.is_file():
            raise OutputError(f"{path.name}: the writer produced no file")
    return {role: drawn[role] for role, _, _ in drawings}


def draw_in_place(drawings: list[Drawing], folder: str | Path) -> dict[str, Path]:
    """:func:`draw_side_by_side` into a private folder inside ``folder``, then each file moved into place whole.

    Each file appears whole and replaces a symlink of its name (never written through); the folder's other
    files stay. The private folder is this process's to remove, whatever happens (a forked child stopped
    mid-drawing leaves nothing behind). ``actuator --out`` writes its plots so.

    Raises:
        OutputError: the folder cannot be written.
    """
    from .outputs import move_into_place, private_folder

    folder = Path(folder)
    with private_folder(folder, ".srl-plots-") as private:
        drawn = draw_side_by_side(drawings, private)
        return {role: move_into_place(path, folder / path.name) for role, path in drawn.items()}


def write_report(result: PlanResult, out_dir: str | Path, *, scene: bool = True) -> dict[str, Path]:
    """Write ``plan.json`` and the plots (and ``scene.html``) into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "plan.json"
    path.write_text(json.dumps(result.to_json(), indent=2) + "\n")
    return {"json": path, **draw_side_by_side(report_drawings(result, scene=scene), out)}


def limit_names(result: PlanResult) -> list[str]:
    """Names of the violated limits, sorted."""
    return sorted({v.limit.value for v in result.verdict.violations})
