"""The MR-hydrostatic actuation line: bandwidth and a force controller tracking the wearer's sway.

Run: python examples/actuator_line.py
"""

import numpy as np

from srl_planner.actuation.bench_reference import paper_experiment_reference
from srl_planner.actuation.force_control import Controller, simulate
from srl_planner.actuation.line_model import LineModel, LoadCase
from srl_planner.actuation.line_response import force_bandwidth

line = LineModel.from_params(load_case=LoadCase.COMPLIANT)  # Table 1 + the paper's compliant test load
print(f"open-loop force bandwidth on the compliant load: {force_bandwidth(line).bandwidth_Hz:.2f} Hz")
ref = paper_experiment_reference(line.dt_s)  # step 50 -> 250 N, then a 100 N chirp to 6 Hz, at 1.5 kHz
wall_m = -0.002 * np.sin(2 * np.pi * ref.t_s)  # [m] the wearer's sway moving the wall
for controller in Controller:
    sim = simulate(line, controller, ref.force_ref_N, env_displacement_m=wall_m)
    rms = float(np.sqrt(np.mean(sim.force_error_N**2)))
    print(f"{controller.value:<12} RMS force error {rms:6.1f} N, peak current {sim.clutch_current_A.max():.2f} A")
