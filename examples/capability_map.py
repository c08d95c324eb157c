"""Force capability of the arm over a wall: how hard it can push, and where.

Run: python examples/capability_map.py [OUT.png]
"""

import sys

import numpy as np

from srl_planner import Arm
from srl_planner.model.statics import capability_map
from srl_planner.model.wearer import Wearer

arm = Arm.default()
wearer = Wearer(arm)
wall_distance_m = 0.55  # [m] from the pelvis frame
forward_m = wall_distance_m - arm.params.mount.forward_m  # [m] from the shoulder axis
heights_m = np.linspace(0.2, 2.0, 181)  # [m] above the ground
up_m = heights_m - wearer.mount_height_m

cmap = capability_map(arm, [forward_m], up_m, direction=(1.0, 0.0))  # push along the wall normal
force_N = cmap.force_N[:, 0]
reachable = np.isfinite(force_N)
edges = np.flatnonzero(np.diff(np.concatenate([[0], reachable.astype(int), [0]])))
bands = ", ".join(f"{heights_m[a]:.2f}-{heights_m[b - 1]:.2f} m" for a, b in zip(edges[::2], edges[1::2], strict=False))
print(f"wall {wall_distance_m} m ahead of the pelvis: reachable within the joint ranges at heights {bands}")
for h in (1.0, 1.2, 1.4, 1.6, 1.8):
    i = int(np.argmin(np.abs(heights_m - h)))
    print(
        f"  at {h:.1f} m: up to {force_N[i]:.1f} N into the wall" if reachable[i] else f"  at {h:.1f} m: out of range"
    )

if len(sys.argv) > 1:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = capability_map(arm, np.linspace(0.0, 0.9, 120), np.linspace(-0.9, 0.9, 240))
    fig, ax = plt.subplots(figsize=(5, 7))
    im = ax.pcolormesh(grid.forward_m, grid.up_m + wearer.mount_height_m, grid.force_N, shading="auto", vmax=150.0)
    fig.colorbar(im, label="largest push along +forward [N]", extend="max")
    ax.set_xlabel("forward of the shoulder axis [m]")
    ax.set_ylabel("height above the ground [m]")
    ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(sys.argv[1], dpi=100)
    print(f"wrote {sys.argv[1]}")
