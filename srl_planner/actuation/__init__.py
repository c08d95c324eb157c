"""Actuation: from joint torques to clutch torques, currents and line pressures, and the line's dynamics.

Sub-modules are imported explicitly (``from srl_planner.actuation.line_model import LineModel``);
this package imports nothing heavy on its own.

* ``hydraulics``: the static chain (pressure, clutch torque, current per cylinder force);
* ``allocation/``: joint torques -> four cylinder forces (exact per tick and per trajectory, OSQP backend);
* ``line_model``, ``line_load``, ``line_response``, ``line_file``: the Table-1 line, its load and
  load cell, bandwidth and backdrive, the paper's eqs. (1)-(7), the ``--line`` file;
* ``modes``, ``force_control``, ``loop_analysis``, ``pi_tuning``, ``bench_reference``: the three
  controllers of Fig. 8, their margins (python-control), the PI tuning and the bench experiment.
"""

__all__: list[str] = [
    "hydraulics",
    "allocation",
    "line_model",
    "line_load",
    "line_response",
    "line_file",
    "modes",
    "force_control",
    "loop_analysis",
    "pi_tuning",
    "bench_reference",
]
