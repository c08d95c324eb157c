"""The scene in a real browser: headless Chromium opens the live (loopback) and the static page.

Each test loads the page, waits until meshcat has applied every command (the
animation is the last), records every network request, scrubs the animation to
a knot of the hold phase and checks in the page that the body, the colours and
the arrow follow the trajectory, then takes a screenshot and checks that it
shows the scene: enough pixels of the wearer's blue-grey and of each link's
torque colour, the arm in front of (screen right of) the wearer at its upper
half, and the force arrow. The overlay (:mod:`srl_planner.viz.overlay`) is read
as a reader sees it: its text gives the time and phase of the scrubbed knot and
moves on while the animation plays, and its colour bar's pixels are the link
colour map; the scene checks leave the overlay's box out of the picture.
Screenshots are kept in ``test-output/screenshots/``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

import time  # noqa: E402

import browser_util as bu  # noqa: E402
from test_viz import no_server_left, viz_server_children  # noqa: E402,F401
from viz_trajectory import panel_trajectory  # noqa: E402

from srl_planner import viz  # noqa: E402
from srl_planner.core.phases import phase_spans  # noqa: E402

READY = "typeof viewer !== 'undefined' && viewer.animator.actions.length > 0"
HOLD_TIME_S = 3.0  # [s] a knot of the hold phase: the arm on the wall, pushing
PLAY_GAP_S = 0.2  # [s] wall-clock time between two readings of the overlay while the animation plays
HUE_TOLERANCE_DEG = 12.0  # [deg] Lambert shading under white light keeps the hue; a link's two colours differ by > 40


def _hue_of_int(color: int) -> float:
    return bu.hue_of(((color >> 16) / 255.0, ((color >> 8) & 0xFF) / 255.0, (color & 0xFF) / 255.0))


@pytest.fixture(scope="module")
def chromium() -> str:
    return bu.chromium_or_skip()


@pytest.fixture(scope="module")
def scene_case(wearer):
    traj = panel_trajectory(wearer, rate_Hz=25.0, hold_s=3.0)
    k = int(np.argmin(np.abs(traj.t - HOLD_TIME_S)))
    assert traj.phase[k] == "hold"
    wall = viz.pelvis_forward_world_m(wearer) + 0.55
    return traj, k, wall


def _node(*path: str) -> str:
    names = ", ".join(repr(p) for p in ("meshcat", "srl", *path))
    return f"viewer.scene_tree.find([{names}]).object"


def overlay_reading(page: bu.DevToolsPage) -> tuple[float, str]:
    """(time [s], phase) the overlay shows after the next browser frame, parsed from its text.

    The overlay's own frame callback was queued a frame before this one, so it has run first.
    """
    page.evaluate("new Promise(r => requestAnimationFrame(r))")
    # one evaluation reads both lines of one frame (the player may move on between two evaluations)
    clock, phase = page.evaluate("['srl-time', 'srl-phase'].map(i => document.getElementById(i).textContent)")
    assert clock.startswith("t = ") and " s of " in clock, clock
    assert phase.startswith("phase ") and ": " in phase, phase
    return float(clock[4:].split(" s of ")[0]), phase.split(": ", 1)[1]


def phase_at(traj, t_s: float) -> str:
    """The phase a reader should see at time t_s: the last span that started at or before it."""
    return [s.kind for s in phase_spans(traj.t, traj.phase) if s.start_s <= t_s + 1e-9][-1]


def check_overlay_while_playing(page: bu.DevToolsPage, traj) -> None:
    """Restart the player; two readings apart in wall-clock time show a later time and its phase.

    The player runs the clip once, then rewinds to its start and stops: on a loaded machine the
    second reading may come after the clip's end. It then counts only as that rewind: the start's
    time and phase exactly, with the player stopped (a frozen or a stale overlay never passes).
    """
    page.evaluate("viewer.animator.reset(); viewer.animator.play(); 1")
    first = overlay_reading(page)
    time.sleep(PLAY_GAP_S)
    second = overlay_reading(page)
    start = (round(float(traj.t[0]), 2), phase_at(traj, float(traj.t[0])))
    rewound = second == start and first != start and page.evaluate("viewer.animator.playing") is False
    assert second[0] > first[0] or rewound, f"the overlay's time did not advance while playing: {first} then {second}"
    for t_s, phase in (first, second):
        assert traj.t[0] <= t_s <= traj.t[-1]
        assert phase == phase_at(traj, t_s), f"at t = {t_s} s the overlay shows {phase!r}"


def check_animation_in_page(page: bu.DevToolsPage, traj, k: int, wearer) -> None:
    """Scrub meshcat's player to knot k and read back what three.js applied and what the overlay says."""
    page.evaluate(
        f"viewer.animator.pause(); viewer.animator.play(); viewer.animator.pause(); "
        f"viewer.animator.seek({float(traj.t[k] - traj.t[0])}); 1"
    )
    position = page.evaluate(f"{_node('wearer')}.position.toArray()")
    np.testing.assert_allclose(position, [traj.mount_offset[k, 0], 0.0, traj.mount_offset[k, 1]], atol=1e-6)
    ratio = np.abs(traj.tau[k]) / wearer.arm.torque_limit
    for j, name in enumerate(("shoulder", "elbow")):
        colour = page.evaluate(f"{_node('arm', name, 'link', '<object>')}.material.color.toArray()")
        np.testing.assert_allclose(colour, viz.torque_ratio_rgb(ratio[j]), atol=1e-6)
    assert page.evaluate(f"{_node('force')}.visible") is True
    assert overlay_reading(page) == (round(float(traj.t[k]), 2), "hold")
    page.evaluate("viewer.animator.seek(0); 1")
    assert page.evaluate(f"{_node('force')}.visible") is False  # no force at the start of the reach
    assert overlay_reading(page) == (round(float(traj.t[0]), 2), "reach")
    # 4 ms before the press: the time reads the press's start, and so does the phase beside it
    press = next(s for s in phase_spans(traj.t, traj.phase) if s.kind == "press")
    page.evaluate(f"viewer.animator.seek({press.start_s - 0.004 - float(traj.t[0])}); 1")
    assert overlay_reading(page) == (round(press.start_s, 2), "press")
    page.evaluate(f"viewer.animator.seek({float(traj.t[k] - traj.t[0])}); 1")


def overlay_box(page: bu.DevToolsPage) -> dict:
    """The overlay's box and its colour bar's inner box [px] on the page."""
    return page.evaluate(
        "(() => { const r = e => { const b = e.getBoundingClientRect();"
        " return {left: b.left, top: b.top, width: b.width, height: b.height,"
        " inner_left: b.left + e.clientLeft, inner_top: b.top + e.clientTop,"
        " inner_width: e.clientWidth, inner_height: e.clientHeight}; };"
        " return {box: r(document.getElementById('srl-overlay')),"
        " bar: r(document.getElementById('srl-legend-bar'))}; })()"
    )


def check_legend(img: np.ndarray, page: bu.DevToolsPage, boxes: dict) -> None:
    """The legend names |τ|/τ_max and its bar's pixels are the link colour map along its width."""
    assert "|τ| / τmax" in page.evaluate("document.getElementById('srl-legend-title').textContent")
    ticks = page.evaluate("document.getElementById('srl-legend-ticks').textContent").split()
    assert ticks == ["0", "0.5", "≥", "1"]
    bar = boxes["bar"]
    assert bar["inner_width"] > 100 and bar["inner_height"] > 5, bar
    row = int(bar["inner_top"] + bar["inner_height"] / 2)
    for fraction in (0.05, 0.3, 0.5, 0.7, 0.95):
        x = int(bar["inner_left"] + fraction * bar["inner_width"])
        ratio = (x + 0.5 - bar["inner_left"]) / bar["inner_width"]
        expected = 255.0 * np.asarray(viz.torque_ratio_rgb(ratio))
        np.testing.assert_allclose(img[row, x].astype(float), expected, atol=6.0, err_msg=f"bar at ratio {ratio:.2f}")


def without_overlay(img: np.ndarray, boxes: dict) -> np.ndarray:
    """The picture with the overlay's box painted white (its text and colour bar are not the scene)."""
    b = boxes["box"]
    out = img.copy()
    top, left = int(b["top"]), int(b["left"])
    out[
        max(top - 1, 0) : int(np.ceil(b["top"] + b["height"])) + 1,
        max(left - 1, 0) : int(np.ceil(b["left"] + b["width"])) + 1,
    ] = 255
    return out


def check_screenshot(img: np.ndarray, traj, k: int, wearer) -> None:
    """The picture shows the wearer, both links in their torque colours, and the force arrow."""
    height, width, _ = img.shape
    white = np.all(img > 245, axis=-1).mean()
    assert 0.3 < white < 0.98, f"{white:.0%} of the picture is white: blank page or no background"
    body = bu.hue_mask(img, _hue_of_int(viz.SceneStyle().wearer_color), HUE_TOLERANCE_DEG, 0.2)
    assert body.sum() > 3000, f"only {body.sum()} wearer pixels"
    ys, xs = np.nonzero(body)
    assert ys.max() - ys.min() > 0.25 * height, "the wearer is not standing in the picture"
    ratio = np.abs(traj.tau[k]) / wearer.arm.torque_limit
    for j, name in enumerate(("shoulder", "elbow")):
        link = bu.hue_mask(img, bu.hue_of(viz.torque_ratio_rgb(ratio[j])), HUE_TOLERANCE_DEG, 0.5)
        assert link.sum() > 100, f"only {link.sum()} pixels of the {name} link's colour"
        ly, lx = np.nonzero(link)
        assert lx.mean() > xs.mean(), f"the {name} link is not in front of the wearer"
        assert ys.min() < ly.mean() < 0.5 * (ys.min() + ys.max()) + 0.1 * height, (
            f"the {name} link is not at chest height"
        )
    arrow = bu.hue_mask(img, _hue_of_int(viz.SceneStyle().force_color), HUE_TOLERANCE_DEG, 0.5)
    assert arrow.sum() > 50, f"only {arrow.sum()} pixels of the force arrow"


def test_live_scene_in_chromium(chromium, wearer, scene_case, tmp_path):
    traj, k, wall = scene_case
    with viz.show(traj, wearer=wearer, wall_forward_world_m=wall, play=False, quiet=True) as view:
        assert urlparse(view.url).hostname == "127.0.0.1"
        with bu.DevToolsPage(chromium) as page:
            page.navigate(view.url)
            page.wait_for(READY)
            check_animation_in_page(page, traj, k, wearer)  # the same overlay script plays in the static test
            img = page.screenshot(tmp_path / "live_scene.png")
            boxes = overlay_box(page)
            check_legend(img, page, boxes)
            requests = list(page.requests)
    hosts = {urlparse(u).hostname for u in requests if urlparse(u).scheme in ("http", "https", "ws", "wss")}
    assert hosts == {"127.0.0.1"}, f"the live page reached beyond loopback: {requests}"
    assert any(u.startswith("ws://127.0.0.1:") for u in requests), "the page opened no websocket"
    check_screenshot(without_overlay(img, boxes), traj, k, wearer)
    assert viz_server_children() == []


def test_static_page_in_chromium(chromium, wearer, scene_case, tmp_path):
    traj, k, wall = scene_case
    path = viz.export_html(traj, tmp_path / "scene.html", wearer=wearer, wall_forward_world_m=wall)
    with bu.DevToolsPage(chromium) as page:
        page.navigate(path.resolve().as_uri())
        page.wait_for(READY)
        assert page.evaluate("viewer.animator.playing") is True  # the exported page plays on opening
        check_overlay_while_playing(page, traj)
        check_animation_in_page(page, traj, k, wearer)
        img = page.screenshot(tmp_path / "static_scene.png")
        boxes = overlay_box(page)
        check_legend(img, page, boxes)
        requests = list(page.requests)
    schemes = {urlparse(u).scheme for u in requests}
    assert schemes <= {"file", "data"}, f"the static page loaded from the network: {requests}"
    check_screenshot(without_overlay(img, boxes), traj, k, wearer)
