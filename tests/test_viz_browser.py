"""The scene in a real browser: headless Chromium opens the live (loopback) and the static page.

Each test loads the page, waits until meshcat has applied every command (the
animation is the last), records every network request, scrubs the animation to
a knot of the hold phase and checks in the page that the body, the colours and
the arrow follow the trajectory, then takes a screenshot and checks that it
shows the scene: enough pixels of the wearer's blue-grey and of each link's
torque colour, the arm in front of (screen right of) the wearer at its upper
half, and the force arrow. Screenshots are kept in ``test-output/screenshots/``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

import browser_util as bu  # noqa: E402
from test_viz import no_server_left, viz_server_children  # noqa: E402,F401
from viz_trajectory import panel_trajectory  # noqa: E402

from srl_planner import viz  # noqa: E402

READY = "typeof viewer !== 'undefined' && viewer.animator.actions.length > 0"
HOLD_TIME_S = 3.0  # [s] a knot of the hold phase: the arm on the wall, pushing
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


def check_animation_in_page(page: bu.DevToolsPage, traj, k: int, wearer) -> None:
    """Scrub meshcat's player to knot k and read back what three.js applied."""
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
    page.evaluate("viewer.animator.seek(0); 1")
    assert page.evaluate(f"{_node('force')}.visible") is False  # no force at the start of the reach
    page.evaluate(f"viewer.animator.seek({float(traj.t[k] - traj.t[0])}); 1")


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
            check_animation_in_page(page, traj, k, wearer)
            img = page.screenshot(tmp_path / "live_scene.png")
            requests = list(page.requests)
    hosts = {urlparse(u).hostname for u in requests if urlparse(u).scheme in ("http", "https", "ws", "wss")}
    assert hosts == {"127.0.0.1"}, f"the live page reached beyond loopback: {requests}"
    assert any(u.startswith("ws://127.0.0.1:") for u in requests), "the page opened no websocket"
    check_screenshot(img, traj, k, wearer)
    assert viz_server_children() == []


def test_static_page_in_chromium(chromium, wearer, scene_case, tmp_path):
    traj, k, wall = scene_case
    path = viz.export_html(traj, tmp_path / "scene.html", wearer=wearer, wall_forward_world_m=wall)
    with bu.DevToolsPage(chromium) as page:
        page.navigate(path.resolve().as_uri())
        page.wait_for(READY)
        assert page.evaluate("viewer.animator.playing") is True  # the exported page plays on opening
        check_animation_in_page(page, traj, k, wearer)
        img = page.screenshot(tmp_path / "static_scene.png")
        requests = list(page.requests)
    schemes = {urlparse(u).scheme for u in requests}
    assert schemes <= {"file", "data"}, f"the static page loaded from the network: {requests}"
    check_screenshot(img, traj, k, wearer)
