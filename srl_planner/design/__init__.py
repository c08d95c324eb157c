"""Design choices: stance, mount place and parameter sweeps.

The wearer's stance and the mount place (:mod:`.stance`, :mod:`.mounts`), and sweeps of
design parameters over the task library (:mod:`.sweep`, :mod:`.pool`).
"""
