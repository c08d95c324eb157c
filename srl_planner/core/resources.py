"""Where the packaged data lives: ``robots/``, ``tasks/`` and the human model.

In a checkout (or an editable install) the folders are the repository's
top-level ``robots/`` and ``tasks/``; in an installed wheel they are shipped
inside the package as ``srl_planner/robots`` and ``srl_planner/tasks``. The
human model is found through the installed ``example-robot-data``
distribution's own file list, never through a machine path.
"""

from __future__ import annotations

import csv
import functools
from importlib import metadata
from pathlib import Path

from .errors import SrlError

__all__ = ["robots_dir", "tasks_dir", "example_robot_data_dir", "human_urdf_path"]

_PACKAGE_DIR = Path(__file__).resolve().parents[1]  # the srl_planner package folder


def _data_dir(name: str) -> Path:
    for candidate in (_PACKAGE_DIR / name, _PACKAGE_DIR.parent / name):
        if candidate.is_dir():
            return candidate
    raise SrlError(f"srl_planner data folder {name!r} not found next to {_PACKAGE_DIR}; reinstall the package")


def robots_dir() -> Path:
    """Folder holding ``srl_2dof.urdf`` and ``srl_2dof.toml``."""
    return _data_dir("robots")


def tasks_dir() -> Path:
    """Folder holding the task library ``*.toml``."""
    return _data_dir("tasks")


@functools.cache
def example_robot_data_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data distribution."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise SrlError("example-robot-data is not installed: pip install example-robot-data") from None
    marker = "example-robot-data/robots/human_description/robots/human.urdf"
    # The RECORD read as CSV rows of text (``dist.files`` makes a path object of each of its thousand
    # rows, 15 ms); an install without one (egg-info) through ``dist.files``.
    record = dist.read_text("RECORD")
    rows = (row[0] for row in csv.reader(record.splitlines()) if row) if record else map(str, dist.files or ())
    for entry in rows:
        if entry.replace("\\", "/").endswith(marker):
            urdf = Path(dist.locate_file(entry)).resolve()
            if urdf.is_file():  # listed but missing: not a usable install
                return urdf.parents[2]
    raise SrlError("the installed example-robot-data has no human_description/robots/human.urdf")


def human_urdf_path() -> Path:
    """Path of example-robot-data's ``human_description/robots/human.urdf``."""
    return example_robot_data_dir() / "human_description" / "robots" / "human.urdf"
