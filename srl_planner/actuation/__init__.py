"""Actuation: from joint torques to clutch torques, currents and line pressures, and the line's dynamics.

Sub-modules are imported explicitly (``from srl_planner.actuation.line_model import LineModel``);
this package imports nothing heavy on its own.
"""

__all__: list[str] = ["line_model", "force_control", "hydraulics", "allocation"]
