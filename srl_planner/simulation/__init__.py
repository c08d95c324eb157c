"""Closed-loop simulation of the coupled arm at the controller rate (1.5 kHz).

``plant`` (arm + four lines + clutch lags + wall, exponential integrator), ``contact`` (the
unilateral wall and the drilling), ``reference`` (the plan on the controller grid, the
disturbances, the measured window), ``controllers`` (the interface and the three force
controllers), ``run`` (one run: measure, control, allocate, integrate), ``linear`` (the
coupled linearisation: loop margins, gain limits).
"""
