"""Joint torques to the four MR clutches: one control tick and a whole trajectory.

Run: python examples/allocate_torques.py
"""

import numpy as np

from srl_planner.actuation.allocation import Allocator, allocate_batch
from srl_planner.actuation.hydraulics import joint_torque_capacity
from srl_planner.core.params import SrlParams

params = SrlParams.default()
print("joint torque capacity of the actuation chain [N·m]:", np.round(joint_torque_capacity(params), 2))
tick = Allocator(params).allocate(np.array([39.0, 0.0]))  # one 1.5 kHz tick, 39 N·m at the shoulder
print("line pressures [MPa]:", np.round(tick.pressure_Pa / 1e6, 3), " currents [A]:", np.round(tick.current_A, 2))
t = np.arange(1500) / 1500.0  # [s]
batch = allocate_batch(params, np.c_[42 * np.sin(5 * t), 20 * np.cos(7 * t)], t)
for v in batch.violations():
    print("needs more than the actuator has:", v.message())
