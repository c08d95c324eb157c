"""srl-plan plan / check: JSON shape, written files, exit codes."""

import contextlib
import csv
import io
import json
import shutil

import srl_planner
from srl_planner.cli import main
from srl_planner.core.resources import tasks_dir
from srl_planner.report.outputs import MANIFEST_NAME
from srl_planner.report.trajectory_csv import trajectory_columns

LINES = ["shoulder+", "shoulder-", "elbow+", "elbow-"]


def _times(node, key=""):
    """Every value of a key ending in ``time_s`` in a JSON document."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _times(v, k)
    elif isinstance(node, list):
        for v in node:
            yield from _times(v, key)
    elif key.endswith("time_s") and isinstance(node, float):
        yield node


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def test_plan_json_and_report_files(tmp_path, planned_as_a_user):
    rc, out, err = run(["plan", str(tasks_dir() / "light_panel_hold.toml"), "--json", "--out", str(tmp_path)])
    assert rc == 0, err
    report = json.loads(out)
    assert {"task", "feasible", "violations", "peaks", "solve_time_s"} <= set(report)
    assert report["feasible"] is True and report["violations"] == []
    assert set(report["peaks"]["joint_torque_Nm"]) == {"shoulder", "elbow"}
    assert list(report["peaks"]["line_pressure_Pa"]) == LINES and list(report["peaks"]["clutch_torque_Nm"]) == LINES
    assert all(p >= 50e3 - 1e-6 for p in report["peaks"]["line_pressure_Pa"].values())  # never below preload
    assert report["version"] == srl_planner.__version__
    assert report["params"]["limits"]["elbow_torque_Nm"] == {"value": 25.0, "source": "paper"}
    assert report["planner"] == {"knots_per_second": 100.0, "intervals": 520}
    units = {p["limit"]: p["unit"] for p in report["limits"]}
    assert units["joint_torque"] == "N·m" and units["line_pressure"] == "Pa" and units["joint_range"] == "rad"
    assert all("unit" in p for p in report["limits"])
    times = list(_times(report))
    assert len(times) > 10 and all(t == round(t, 6) for t in times)  # to the knot, no float noise
    load = report["wearer_load"]
    assert {"right_hip_Z", "left_knee_Z", "right_ankle_Z", "middle_lumbar_Z"} <= set(load["joints"])
    weight_N = 2.7 * 9.81
    assert load["mount_wrench_at_peak_force"]["force_N"][2] < -weight_N * 0.9  # the wearer carries the arm
    assert set(report["tracking"]["controllers"]) == {"open_loop", "force_pi", "pressure_pi"}
    for name in (
        "plan.json",
        "trajectory.csv",
        "joint_motion.png",
        "joint_torques.png",
        "contact_force.png",
        "allocation.png",
        "scene.html",
        "wearer_load.png",
        "tracking.png",
    ):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert json.loads((tmp_path / "plan.json").read_text())["task"] == "light_panel_hold"
    manifest = json.loads((tmp_path / MANIFEST_NAME).read_text())
    assert "trajectory.csv" in manifest["files"] and "tracking.png" in manifest["files"]
    with open(tmp_path / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header == trajectory_columns()
    for column in ("t_s", "phase", "q_shoulder_rad", "v_elbow_rad_s", "a_elbow_rad_s2", "tau_shoulder_Nm"):
        assert column in header
    for column in ("force_normal_N", "pressure_shoulder+_Pa", "clutch_torque_elbow-_Nm", "current_elbow+_A"):
        assert column in header
    data = rows[1:]
    assert len(data) == 520 + 1  # one row per knot
    t = [float(r[0]) for r in data]
    assert t[0] == 0.0 and all(b > a for a, b in zip(t, t[1:], strict=False)) and abs(t[-1] - 5.2) < 1e-9
    assert {r[1] for r in data} == {"reach", "press", "hold", "release"}
    col = {name: i for i, name in enumerate(header)}
    hold = [r for r in data if r[1] == "hold"]
    assert all(abs(float(r[col["force_normal_N"]]) - 40.0) < 1e-6 for r in hold)  # the task's 40 N
    tau_peak = max(abs(float(r[col["tau_elbow_Nm"]])) for r in data)
    assert abs(tau_peak - report["peaks"]["joint_torque_Nm"]["elbow"]) < 1e-6
    p_peak = max(float(r[col["pressure_elbow-_Pa"]]) for r in data)
    assert abs(p_peak - report["peaks"]["line_pressure_Pa"]["elbow-"]) <= 1e-6 * p_peak


def test_plan_infeasible_exit_1_with_reasons(tmp_path, planned_as_a_user):
    # The folder holds an earlier feasible run's files: the infeasible run must not leave them.
    for name in ("plan.json", "tracking.png", "wearer_load.png"):
        (tmp_path / name).write_text("earlier run")
    (tmp_path / MANIFEST_NAME).write_text(json.dumps({"files": ["plan.json", "tracking.png", "wearer_load.png"]}))
    (tmp_path / "my_notes.txt").write_text("not an output")
    task = str(tasks_dir() / "heavy_panel_friction.toml")
    rc, out, err = run(["plan", task, "--json", "--out", str(tmp_path), "--no-scene"])
    assert rc == 1
    report = json.loads(out)
    assert report["feasible"] is False
    (v,) = [v for v in report["violations"] if v["limit"] == "friction"]
    assert v["value"] > v["bound"] and v["time_s"] is not None
    exceed = [(v["value"] - v["bound"]) / abs(v["bound"]) for v in report["violations"]]
    assert exceed == sorted(exceed, reverse=True)  # worst first, relative to its bound
    assert all("unit" in v and "relaxed" in v for v in report["violations"])
    names = sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("."))
    assert "tracking.png" not in names and "wearer_load.png" not in names and "my_notes.txt" in names
    assert {"plan.json", "trajectory.csv", "joint_torques.png"} <= set(names)
    assert json.loads((tmp_path / "plan.json").read_text())["feasible"] is False
    assert "srl-plan plan: planning heavy_panel_friction" in err  # a stage line on stderr


def test_check_exit_codes(tmp_path, planned_as_a_user):
    shutil.copy(tasks_dir() / "reach_too_fast.toml", tmp_path / "a_ok.toml")
    wrong = (tasks_dir() / "reach_too_fast.toml").read_text().replace('limits = ["joint_velocity"]', "")
    (tmp_path / "b_wrong.toml").write_text(wrong.replace("feasible = false", "feasible = true"))
    no_expect = (tasks_dir() / "reach_too_fast.toml").read_text().split("[expect]")[0]
    (tmp_path / "c_unchecked.toml").write_text(no_expect)
    rc, out, err = run(["check", str(tmp_path)])
    assert rc == 1 and "MISMATCH" in out and "1/2 tasks match their expectation; 1 unchecked" in out
    assert "[1/3] a_ok.toml" in err
    assert any(line.rstrip().endswith("unchecked") for line in out.splitlines())  # reported, not a failure
    (tmp_path / "d_bad.toml").write_bytes(b"\xff not toml")
    rc, out, _ = run(["check", str(tmp_path)])
    assert rc == 2 and "INVALID" in out and "1/3 tasks match" in out
