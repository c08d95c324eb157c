"""meshcat scene, animation, loopback server and static export (no browser; see test_viz_browser.py)."""

from __future__ import annotations

import json
import os
import socket
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from viz_trajectory import panel_trajectory  # noqa: E402

from srl_planner import cli  # noqa: E402
from srl_planner.core.errors import InputError  # noqa: E402
from srl_planner.viz import (  # noqa: E402
    MeshcatServer,
    SceneStyle,
    ServerError,
    animate,
    build_scene,
    export_html,
    external_urls,
    overlay_data,
    pelvis_forward_world_m,
    resolve_source,
    scene_pose,
    torque_ratio_rgb,
)


class RecordingWindow:
    """Stands in for meshcat's window: keeps the lowered commands instead of sending them."""

    def __init__(self):
        self.commands: list[dict] = []

    def send(self, command) -> None:
        self.commands.append(command.lower())

    def close(self) -> None:
        pass


def recording_visualizer():
    import warnings

    with warnings.catch_warnings():  # meshcat imports zmq.eventloop.ioloop, deprecated since pyzmq 17
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat

    window = RecordingWindow()
    return meshcat.Visualizer(window=window), window


def viz_server_children() -> list[int]:
    """Pids of this process's children that run the meshcat server module."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == os.getpid() and "srl_planner.viz.server" in cmdline:
            found.append(int(entry.name))
    return found


def listening(port: int) -> list[tuple[str, str, str]]:
    """(table, local address hex, socket inode) of every listening TCP socket on ``port`` (/proc/net/tcp, tcp6).

    The inode names the socket itself: once a server's socket is closed, another test's server (the other
    worker) may listen on the same port at once, with another inode.
    """
    rows = []
    for table in ("tcp", "tcp6"):
        for line in Path(f"/proc/net/{table}").read_text().splitlines()[1:]:
            fields = line.split()
            address, port_hex = fields[1].rsplit(":", 1)
            if fields[3] == "0A" and int(port_hex, 16) == port:
                rows.append((table, address, fields[9]))
    return rows


def still_open(port: int, sockets: list[tuple[str, str, str]]) -> list[tuple[str, str, str]]:
    """Those of ``sockets`` (rows of :func:`listening` on ``port``) that still listen."""
    return [row for row in listening(port) if row in sockets]


@pytest.fixture(autouse=True)
def no_server_left():
    yield
    assert viz_server_children() == [], "a meshcat server outlived its test"


@pytest.fixture(scope="module")
def short_trajectory(wearer):
    return panel_trajectory(wearer, rate_Hz=20.0, hold_s=1.0)


# -- colours ------------------------------------------------------------------


def _hue(rgb) -> float:
    r, g, b = rgb
    mx, mn = max(rgb), min(rgb)
    if mx == mn:
        return 0.0
    if mx == r:
        return (60.0 * (g - b) / (mx - mn)) % 360.0
    if mx == g:
        return 60.0 * ((b - r) / (mx - mn) + 2.0)
    return 60.0 * ((r - g) / (mx - mn) + 4.0)


def test_torque_colour_runs_green_yellow_red():
    assert _hue(torque_ratio_rgb(0.0)) == pytest.approx(120.0)
    assert 45.0 <= _hue(torque_ratio_rgb(0.5)) <= 65.0  # yellow
    assert _hue(torque_ratio_rgb(1.0)) == pytest.approx(0.0)
    assert torque_ratio_rgb(3.0) == torque_ratio_rgb(1.0)  # saturated beyond the limit
    hues = [_hue(torque_ratio_rgb(r)) for r in np.linspace(0.0, 1.0, 41)]
    assert all(a > b for a, b in zip(hues[:-1], hues[1:], strict=True))


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_torque_colour_rejects_bad_ratio(bad):
    with pytest.raises(InputError, match="torque ratio"):
        torque_ratio_rgb(bad)


# -- placements against the closed-form planar arm ---------------------------------


def test_scene_pose_matches_closed_form_arm(wearer, rng):
    arm, chain = wearer.arm, wearer.arm.chain
    style = SceneStyle()
    for _ in range(8):
        q = rng.uniform(arm.lower, arm.upper)
        offset = rng.uniform(-0.05, 0.05, size=2)
        force = rng.uniform(-40.0, 40.0, size=2)
        pose = scene_pose(wearer, q, offset, force, style=style)
        mount = wearer.transform_mount_to_world(offset).translation
        q1, q12 = q[0], q[0] + q[1]
        elbow = mount + chain.l1 * np.array([np.cos(q1), 0.0, np.sin(q1)])
        ee = elbow + chain.l2 * np.array([np.cos(q12), 0.0, np.sin(q12)])
        np.testing.assert_allclose(pose.joints["shoulder"][:3, 3], mount, atol=1e-12)
        np.testing.assert_allclose(pose.joints["elbow"][:3, 3], elbow, atol=1e-12)
        np.testing.assert_allclose(pose.ee_world_m, ee, atol=1e-12)
        # the human moves rigidly with the pelvis offset (forward = x, up = z)
        np.testing.assert_allclose(pose.wearer[:3, :3], np.eye(3), atol=1e-12)
        np.testing.assert_allclose(pose.wearer[:3, 3], [offset[0], 0.0, offset[1]], atol=1e-12)
        # link 2 turns about -y by q1 + q2: its x axis is (cos, 0, sin)
        np.testing.assert_allclose(pose.joints["elbow"][:3, 0], [np.cos(q12), 0.0, np.sin(q12)], atol=1e-12)
        # torque ratio from closed-form statics: tau = g(q) + J^T f
        s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
        J = np.array(
            [[-chain.l1 * s1 - chain.l2 * s12, -chain.l2 * s12], [chain.l1 * c1 + chain.l2 * c12, chain.l2 * c12]]
        )
        g = chain.g * np.array(
            [(chain.m1 * chain.c1 + chain.m2 * chain.l1) * c1 + chain.m2 * chain.c2 * c12, chain.m2 * chain.c2 * c12]
        )
        np.testing.assert_allclose(pose.torque_ratio, np.abs(g + J.T @ force) / arm.torque_limit, rtol=1e-9)
        # the arrow ends at the end-effector, points along the force, its length scales with it
        force_world = np.array([force[0], 0.0, force[1]])
        np.testing.assert_allclose(pose.force_world_N, force_world, atol=1e-12)
        axis = pose.arrow_base[:3, 1]
        np.testing.assert_allclose(axis, force_world / np.linalg.norm(force_world), atol=1e-12)
        tip = pose.arrow_base[:3, 3] + axis * (pose.arrow_shaft_m + pose.arrow_head_m)
        np.testing.assert_allclose(tip, ee, atol=1e-12)
        assert pose.arrow_shaft_m + pose.arrow_head_m == pytest.approx(
            np.linalg.norm(force) * style.force_scale_m_per_N
        )
        assert 0.0 < pose.arrow_head_m <= style.arrow_head_m
        assert pose.force_visible


def test_no_force_draws_no_arrow(wearer):
    assert not scene_pose(wearer, (0.3, 0.4), force_on_env_N=(0.0, 0.0)).force_visible


# -- the commands sent to meshcat -------------------------------------------------------


def _set_objects(window):
    return {c["path"]: c for c in window.commands if c["type"] == "set_object"}


def _last_transform(window, path):
    return (
        np.array([c for c in window.commands if c["type"] == "set_transform" and c["path"] == path][-1]["matrix"])
        .reshape(4, 4)
        .T
    )


def test_build_scene_draws_every_part(wearer):
    vis, window = recording_visualizer()
    wall_x = 0.67
    build_scene(vis, wearer, q_arm=(0.2, 0.5), force_on_env_N=(23.0, 0.0), wall_forward_world_m=wall_x)
    objects = _set_objects(window)
    for geom in wearer.human_visual_model.geometryObjects:
        assert f"/meshcat/srl/wearer/{geom.name}" in objects
    for path in (
        "wearer/mount",
        "arm/shoulder/link",
        "arm/elbow/link",
        "arm/elbow/ee",
        "contact",
        "force/shaft",
        "force/head",
        "wall",
    ):
        assert f"/meshcat/srl/{path}" in objects
    # the wall's face sits at the given x
    wall = _last_transform(window, "/meshcat/srl/wall")
    assert wall[0, 3] - SceneStyle().wall_thickness_m / 2 == pytest.approx(wall_x)
    # link 1's tube is as long and as thick as the model's link
    tube = objects["/meshcat/srl/arm/shoulder/link"]["object"]["geometries"][0]
    assert tube["height"] == pytest.approx(wearer.arm.chain.l1)
    assert tube["radiusTop"] == pytest.approx(wearer.arm.params.arm.link_radius_m)
    # a link's colour is its torque ratio's colour
    pose = scene_pose(wearer, (0.2, 0.5), force_on_env_N=(23.0, 0.0))
    colour = objects["/meshcat/srl/arm/elbow/link"]["object"]["materials"][0]["color"]
    expected = torque_ratio_rgb(pose.torque_ratio[1])
    assert colour == sum(int(round(255 * c)) << s for c, s in zip(expected, (16, 8, 0), strict=True))


def test_build_scene_without_wall_draws_none(wearer):
    vis, window = recording_visualizer()
    build_scene(vis, wearer)
    assert "/meshcat/srl/wall" not in _set_objects(window)


def test_animation_follows_the_trajectory(wearer, short_trajectory):
    traj = short_trajectory
    vis, window = recording_visualizer()
    fps = 30
    animate(vis, traj, wearer, fps=fps, play=False)
    (command,) = [c for c in window.commands if c["type"] == "set_animation"]
    assert command["options"]["play"] is False
    clips = {a["path"]: {t["name"]: t["keys"] for t in a["clip"]["tracks"]} for a in command["animations"]}
    assert all(a["clip"]["fps"] == fps for a in command["animations"])
    n = len(traj)

    body = clips["/meshcat/srl/wearer"][".position"]
    assert [k["time"] for k in body] == pytest.approx(list((traj.t - traj.t[0]) * fps))
    np.testing.assert_allclose(
        [k["value"] for k in body], np.c_[traj.mount_offset[:, 0], np.zeros(n), traj.mount_offset[:, 1]], atol=1e-12
    )
    # link 2's orientation: rotation by q1 + q2 about -y, quaternion (x, y, z, w) up to sign
    theta = traj.q[:, 0] + traj.q[:, 1]
    quats = np.array([k["value"] for k in clips["/meshcat/srl/arm/elbow"][".quaternion"]])
    expected = np.c_[np.zeros(n), -np.sin(theta / 2), np.zeros(n), np.cos(theta / 2)]
    np.testing.assert_allclose(np.abs(np.sum(quats * expected, axis=1)), 1.0, atol=1e-9)
    # colours from |tau| / limit, knot by knot
    ratio = np.abs(traj.tau) / wearer.arm.torque_limit
    for j, name in enumerate(("shoulder", "elbow")):
        colours = [k["value"] for k in clips[f"/meshcat/srl/arm/{name}/link/<object>"][".material.color"]]
        np.testing.assert_allclose(colours, [torque_ratio_rgb(r) for r in ratio[:, j]], atol=1e-12)
    # the arrow shows while a force acts, and its length follows the force
    style = SceneStyle()
    magnitude = np.linalg.norm(traj.force_on_env, axis=1)
    visible = [k["value"] for k in clips["/meshcat/srl/force"][".visible"]]
    assert visible == list(magnitude > style.force_shown_above_N)
    assert any(visible) and not all(visible)
    shaft = np.array([k["value"][1] for k in clips["/meshcat/srl/force/shaft"][".scale"]])
    head = np.array([k["value"][1] for k in clips["/meshcat/srl/force/head"][".scale"]]) * style.arrow_head_m
    on = magnitude > style.force_shown_above_N
    np.testing.assert_allclose(shaft[on] + head[on], magnitude[on] * style.force_scale_m_per_N, atol=1e-12)


def test_resolve_source_reads_a_plan_result(wearer, short_trajectory):
    result = SimpleNamespace(
        trajectory=short_trajectory, wearer=wearer, task=SimpleNamespace(wearer=SimpleNamespace(wall_distance_m=0.55))
    )
    src = resolve_source(result)
    assert src.wearer is wearer
    assert src.wall_forward_world_m == pytest.approx(pelvis_forward_world_m(wearer) + 0.55)
    assert resolve_source(result, wall_forward_world_m=0.9).wall_forward_world_m == 0.9
    with pytest.raises(InputError, match="no wearer"):
        resolve_source(short_trajectory)
    with pytest.raises(InputError, match="Trajectory or a result"):
        resolve_source(np.zeros((3, 2)), wearer)
    with pytest.raises(InputError, match="no trajectory"):
        resolve_source(SimpleNamespace(trajectory=None, wearer=wearer))


def test_bad_wall_position_is_refused(wearer):
    vis, _ = recording_visualizer()
    with pytest.raises(InputError, match="wall_forward_world_m"):
        build_scene(vis, wearer, wall_forward_world_m=float("nan"))


# -- the server -------------------------------------------------------------------------------


def test_server_binds_loopback_only_and_stops():
    with MeshcatServer() as server:
        assert server.running
        assert server.web_url.startswith("http://127.0.0.1:") and server.zmq_url.startswith("tcp://127.0.0.1:")
        sockets = {}
        for port in (server.web_port, server.zmq_port):
            rows = sockets[port] = listening(port)
            assert rows, f"nothing listens on port {port}"
            assert [r[:2] for r in rows] == [("tcp", "0100007F")] * len(rows), f"port {port} listens beyond 127.0.0.1"
        pid = server.pid
    assert not server.running
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert all(still_open(port, rows) == [] for port, rows in sockets.items())


def test_server_on_a_busy_port_fails_cleanly():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(ServerError, match=f"web_port = {port}"):
            MeshcatServer(web_port=port)
    with pytest.raises(ServerError, match="not a TCP port"):
        MeshcatServer(web_port=0)


# -- the static page ---------------------------------------------------------------------------


def test_export_html_is_self_contained(wearer, short_trajectory, tmp_path):
    path = export_html(short_trajectory, tmp_path / "scene.html", wearer=wearer, wall_forward_world_m=0.55)
    html = path.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in html and "handle_command_bytearray" in html
    assert external_urls(html) == []
    assert "<script src" not in html.replace(" ", "")
    assert len(html) > 1_000_000  # the human meshes are inlined
    # the overlay (colour legend, time and phase) sits in the page once, after the viewer, with the plan's data
    assert html.count('id="srl-overlay"') == 1
    assert html.index("MeshCat.Viewer(") < html.index('id="srl-overlay"') < html.rindex("</body>")
    start = html.index('<script type="application/json" id="srl-overlay-data">')
    text = html[html.index(">", start) + 1 : html.index("</script>", start)]
    assert json.loads(text) == json.loads(json.dumps(overlay_data(short_trajectory, wearer)))


def test_overlay_data_is_the_plan_phase_table_and_torque_ratios(wearer, short_trajectory):
    traj = short_trajectory
    data = overlay_data(traj, wearer)
    assert (data["t0_s"], data["t_end_s"]) == (traj.t[0], traj.t[-1])
    assert [p["kind"] for p in data["phases"]] == ["reach", "press", "hold", "release"]
    for p in data["phases"]:  # each span starts at the first knot of its phase
        first = int(np.flatnonzero(traj.phase == p["kind"])[0])
        assert p["start_s"] == traj.t[first]
    assert data["phases"][-1]["end_s"] == traj.t[-1]
    limit = np.array(wearer.arm.params.limits.torque_Nm)  # [N·m] the design file's joint torque limits
    np.testing.assert_allclose(np.array(data["ratio"]).T, np.abs(traj.tau) / limit, atol=5e-5)
    np.testing.assert_allclose(data["force_N"], np.hypot(*traj.force_on_env.T), atol=5e-4)
    assert max(data["force_N"]) == pytest.approx(23.0, abs=1e-3)  # the hand-made hold force


def test_external_url_check_finds_network_resources():
    page = '<html><script src="https://cdn.example.com/three.js"></script><img src="pics/a.png"></html>'
    assert external_urls(page) == ["https://cdn.example.com/three.js", "pics/a.png"]
    assert (
        external_urls('var ns = "http://www.w3.org/1999/xhtml"; fetch("data:application/octet-binary;base64,AA")') == []
    )
    assert external_urls('fetch("http://example.org/scene.bin")') == ["http://example.org/scene.bin"]
    # attributes in any case, spaces around '=', data:/#/javascript: targets skipped; a URL after a
    # protocol-relative one is still found
    mixed = '<IMG Src = "a.png"><a HREF=\'#top\'><script sRc="data:x"></script><a href="javascript:f()">'
    assert external_urls(mixed + "//cdn.example.com/x/http://example.net/y") == ["a.png", "http://example.net/y"]
    # a character whose lower case is longer (offsets move): the same answer as in plain text
    assert external_urls("\u0130" + mixed) == external_urls(mixed) == ["a.png"]


def test_external_url_check_finds_all_one_case_insensitive_pattern_finds(rng):
    """The fast scan finds every address one case-insensitive regular expression over the page finds
    (and may find more: it also reads an attribute inside another's value)."""
    from srl_planner.viz.api import _FETCH_SITE as pattern  # the one case-insensitive pattern (its fallback)

    def attribute() -> str:  # a src/href in random case, spaces, a quote, a value (some skipped), maybe closed
        name = "".join(c.upper() if rng.random() < 0.5 else c for c in rng.choice(["src", "href", "xsrc", "\u017frc"]))
        quote = rng.choice(["'", '"'])
        value = rng.choice(
            [
                "a.png",
                "data:x",
                "DATA:x",
                "#top",
                "javascript:f()",
                "JavaScript:f()",
                "http://example.net/y",
                "src=",
                "",
            ]
        )
        end = quote if rng.random() < 0.8 else ""
        return f"{name}{' ' * int(rng.integers(0, 2))}={' ' * int(rng.integers(0, 2))}{quote}{value}{end}"

    found_some = 0
    for _ in range(300):
        junk = list("<> ab/=\"'")
        text = "".join(attribute() if rng.random() < 0.3 else rng.choice(junk) for _ in range(int(rng.integers(0, 12))))
        expected, found = set(pattern.findall(text)), set(external_urls(text))
        assert expected <= found, text
        assert not {u for u in found if u.lower().startswith(("data:", "javascript:", "#"))}, text
        found_some += bool(expected)
    assert found_some > 30  # the draws do hold attributes


def test_export_html_needs_an_existing_folder(wearer, short_trajectory, tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        export_html(short_trajectory, tmp_path / "missing" / "scene.html", wearer=wearer)


# -- srl-plan view -------------------------------------------------------------------------------


@pytest.fixture
def planned(monkeypatch, wearer, short_trajectory):
    """``plan_task`` / ``load_task`` replaced by the hand-made trajectory (the view command's wiring only)."""
    import srl_planner.pipeline  # noqa: F401  (imported first, so it keeps the real load_task)

    task = SimpleNamespace(
        name="hand_made", wearer=SimpleNamespace(wall_distance_m=0.55), phases=(), duration_s=0.0, file=None
    )
    result = SimpleNamespace(trajectory=short_trajectory, wearer=wearer, task=task, feasible=True)

    class FakePipeline:
        def __init__(self, params=None, planner_options=None):
            pass

        def plan(self, task):
            return result

    monkeypatch.setattr("srl_planner.tasks.load_task", lambda path: task)
    monkeypatch.setattr("srl_planner.pipeline.Pipeline", FakePipeline)
    return result


def test_view_serves_for_a_while_then_stops(planned, capsys):
    code = cli.main(["view", "any.toml", "--no-browser", "--duration-s", "0.3"])
    out = capsys.readouterr().out
    assert code == 0
    assert "hand_made: feasible" in out
    assert "http://127.0.0.1:" in out
    assert "meshcat server stopped" in out


@pytest.mark.parametrize(("args", "message"), [(["--duration-s", "-1"], "--duration-s"), (["--port", "0"], "--port")])
def test_view_rejects_bad_options(planned, capsys, args, message):
    code = cli.main(["view", "any.toml", "--no-browser", *args])
    assert code == 2
    assert message in capsys.readouterr().err


def test_server_stops_when_its_parent_dies(tmp_path):
    """A parent killed outright (no atexit) must not leave its server running."""
    import signal
    import subprocess
    import time

    script = (
        "import sys, time; from srl_planner.viz.server import MeshcatServer; s = MeshcatServer(); "
        "print(s.pid, s.web_port, flush=True); time.sleep(60)"
    )
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        pid, port = (int(v) for v in parent.stdout.readline().split())
        sockets = listening(port)
        assert sockets
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        parent.stdout.close()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and Path(f"/proc/{pid}").exists():
        time.sleep(0.1)
    assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split()[2]
    assert still_open(port, sockets) == []


def test_browser_tests_skip_without_chromium_but_fail_in_ci(monkeypatch):
    import browser_util

    monkeypatch.setattr(browser_util.shutil, "which", lambda name: None)
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="no Chromium"):
        browser_util.chromium_or_skip()
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true"):
        browser_util.chromium_or_skip()


def test_view_plans_a_real_task(capsys, planned_as_a_user):
    from srl_planner.core.resources import tasks_dir

    code = cli.main(["view", str(tasks_dir() / "light_panel_hold.toml"), "--no-browser", "--duration-s", "0.2"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "http://127.0.0.1:" in out


def test_view_of_a_task_judged_before_any_plan_prints_the_verdict_and_exits_1(capsys, monkeypatch):
    from srl_planner.core.resources import tasks_dir
    from srl_planner.viz import server

    def no_server(*args, **kwargs):
        raise AssertionError("a server was started with nothing to show")

    monkeypatch.setattr(server.MeshcatServer, "__init__", no_server)
    code = cli.main(["view", str(tasks_dir() / "wall_out_of_reach.toml"), "--no-browser", "--duration-s", "0", "-q"])
    captured = capsys.readouterr()
    assert code == 1 and captured.err == ""
    assert "Task wall_out_of_reach: INFEASIBLE" in captured.out and "beyond the arm's reach" in captured.out
    assert captured.out.rstrip().endswith("nothing to show: no plan was made")
