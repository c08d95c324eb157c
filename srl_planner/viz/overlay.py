"""The scene's overlay: the |τ|/τ_max colour legend, and the time and phase while the animation plays.

meshcat draws 3-D objects only; text that stays put in the window is plain HTML over its
canvas. :func:`scene_overlay` renders one HTML fragment (a style, a box of text, the colour
bar, the plan's phase table as JSON, and a script); :mod:`.server` inserts it before
``</body>`` of both pages, the live viewer page and the exported static page.

The script reads meshcat's animation clock on every browser frame: the largest ``time`` of
the player's actions (``viewer.animator.actions[i].time``, seconds from the first knot),
which play, pause, reset and the time slider all move, plus the first knot's time. It shows

* the time ``t = 3.00 s of 5.30 s`` and the phase ``phase 3 of 4: hold`` at the time shown (from
  :func:`~srl_planner.core.phases.phase_spans`: a phase runs from its first knot to the
  next phase's first knot; 0.996 s reads ``1.00 s`` and the phase that starts at 1.00 s);
* the colour bar of the link colours, stops sampled from
  :func:`~srl_planner.viz.style.torque_ratio_rgb` (piecewise linear in r, g, b, so the
  browser's linear blend between the stops is the map itself), ticks 0, 0.5, >= 1;
* each joint's |τ|/τ_max and the force on the wall at that time (linear between knots, as
  meshcat blends the colours and the arrow), with the arrow's scale.

Everything it shows is computed here; the script writes text only through ``textContent``
and loads nothing.
"""

from __future__ import annotations

import json

import numpy as np

from ..core.phases import phase_spans
from ..model.wearer import Wearer
from ..planning.trajectory import Trajectory
from .pose import ARM_JOINTS, torque_ratio
from .style import SceneStyle, torque_ratio_rgb

__all__ = ["scene_overlay", "overlay_data", "LEGEND_STOPS", "OVERLAY_ID"]

OVERLAY_ID = "srl-overlay"
LEGEND_STOPS = tuple(i / 20.0 for i in range(21))  # ratios at which the colour bar samples the map
_BAR_WIDTH_PX = 200

_STYLE = """
#srl-overlay {
    position: fixed; left: 12px; top: 12px; z-index: 10; pointer-events: none;
    padding: 8px 10px; background: rgba(255, 255, 255, 0.88); border: 1px solid #888; border-radius: 4px;
    font: 14px/1.35 sans-serif; color: #222;
}
#srl-overlay .srl-strong { font-weight: bold; }
#srl-legend-bar { width: %(bar)dpx; height: 14px; margin: 3px 0 1px 0; border: 1px solid #555; }
#srl-legend-ticks { width: %(bar)dpx; height: 16px; position: relative; font-size: 12px; }
#srl-legend-ticks span { position: absolute; top: 0; white-space: nowrap; }
"""

_BODY = """
<div id="srl-overlay">
    <div id="srl-time" class="srl-strong"></div>
    <div id="srl-phase"></div>
    <div id="srl-legend">
        <div id="srl-legend-title">link colour: |&tau;| / &tau;<sub>max</sub></div>
        <div id="srl-legend-bar" style="background: %(gradient)s;"></div>
        <div id="srl-legend-ticks">
            <span style="left: 0;">0</span>
            <span style="left: 50%%; transform: translateX(-50%%);">0.5</span>
            <span style="right: 0;">&ge; 1</span>
        </div>
    </div>
    <div id="srl-ratios"></div>
    <div id="srl-force"></div>
</div>
"""

_SCRIPT = """
(function () {
    "use strict";
    var data = JSON.parse(document.getElementById("srl-overlay-data").textContent);
    var timeBox = document.getElementById("srl-time");
    var phaseBox = document.getElementById("srl-phase");
    var ratioBox = document.getElementById("srl-ratios");
    var forceBox = document.getElementById("srl-force");
    function clock() {
        var actions = (typeof viewer !== "undefined" && viewer.animator) ? viewer.animator.actions : [];
        var t = 0;
        for (var i = 0; i < actions.length; i++) { t = Math.max(t, actions[i].time); }
        return data.t0_s + t;
    }
    function phaseIndex(t) {
        var found = 0;
        for (var i = 0; i < data.phases.length; i++) {
            if (data.phases[i].start_s <= t + 1e-9) { found = i; } else { break; }
        }
        return found;
    }
    function between(xs, ys, t) {
        if (t <= xs[0]) { return ys[0]; }
        var n = xs.length - 1;
        if (t >= xs[n]) { return ys[n]; }
        var lo = 0, hi = n;
        while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (xs[mid] <= t) { lo = mid; } else { hi = mid; } }
        var s = (t - xs[lo]) / (xs[hi] - xs[lo]);
        return ys[lo] + s * (ys[hi] - ys[lo]);
    }
    function show(box, text) {  // writing only changes keeps a paused page from repainting
        if (box.textContent !== text) { box.textContent = text; }
    }
    var shown = null;
    function update() {
        var t = clock();
        if (t !== shown) {
            shown = t;
            var t_text = t.toFixed(2);
            show(timeBox, "t = " + t_text + " s of " + data.t_end_s.toFixed(2) + " s");
            if (data.phases.length > 0) {  // the phase at the time shown (0.996 s reads "1.00 s": press, not reach)
                var i = phaseIndex(parseFloat(t_text));
                show(phaseBox, "phase " + (i + 1) + " of " + data.phases.length + ": " + data.phases[i].kind);
            }
            var parts = [];
            for (var j = 0; j < data.joints.length; j++) {
                parts.push(data.joints[j] + " " + between(data.knot_t_s, data.ratio[j], t).toFixed(2));
            }
            show(ratioBox, "now: " + parts.join(" \u00b7 "));
            show(forceBox, "force on the wall " + between(data.knot_t_s, data.force_N, t).toFixed(1) + " N"
                + " (arrow " + data.arrow_cm_per_N.toPrecision(2) + " cm/N)");
        }
        window.requestAnimationFrame(update);
    }
    update();
})();
"""


def _css_rgb(rgb) -> str:
    r, g, b = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgb)
    return f"rgb({r}, {g}, {b})"


def overlay_data(trajectory: Trajectory, wearer: Wearer, style: SceneStyle | None = None) -> dict:
    """What the overlay's script reads: the time span, the phase table, the knots' torque ratios and forces."""
    style = style or SceneStyle()
    t = np.asarray(trajectory.t, dtype=float)
    ratio = torque_ratio(wearer.arm, trajectory.tau)
    return {
        "t0_s": float(t[0]),
        "t_end_s": float(t[-1]),
        "phases": [{"kind": s.kind, "start_s": s.start_s, "end_s": s.end_s} for s in phase_spans(t, trajectory.phase)],
        "joints": list(ARM_JOINTS),
        "knot_t_s": [float(x) for x in t],
        "ratio": [[round(float(r), 4) for r in ratio[:, j]] for j in range(len(ARM_JOINTS))],
        "force_N": [
            round(float(f), 3) for f in np.linalg.norm(np.asarray(trajectory.force_on_env, dtype=float), axis=1)
        ],
        "arrow_cm_per_N": 100.0 * style.force_scale_m_per_N,
    }


def scene_overlay(trajectory: Trajectory, wearer: Wearer, style: SceneStyle | None = None) -> str:
    """The overlay's HTML fragment for ``trajectory`` drawn on ``wearer`` (see the module docstring)."""
    gradient = (
        "linear-gradient(to right, "
        + ", ".join(f"{_css_rgb(torque_ratio_rgb(s))} {100.0 * s:g}%" for s in LEGEND_STOPS)
        + ")"
    )
    # "<" escaped as \\u003c keeps the JSON valid and no text can close the script element.
    payload = json.dumps(overlay_data(trajectory, wearer, style), allow_nan=False).replace("<", "\\u003c")
    return (
        f"<style>{_STYLE % {'bar': _BAR_WIDTH_PX}}</style>"
        + _BODY % {"gradient": gradient}
        + f'<script type="application/json" id="srl-overlay-data">{payload}</script>'
        + f"<script>{_SCRIPT}</script>\n"
    )
