"""srl-plan plan / check: JSON shape, written files, exit codes."""

import contextlib
import io
import json
import shutil

from srl_planner.cli import main
from srl_planner.resources import tasks_dir


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def test_plan_json_and_report_files(tmp_path):
    rc, out, _ = run(["plan", str(tasks_dir() / "light_panel_hold.toml"), "--json", "--out", str(tmp_path)])
    assert rc == 0
    report = json.loads(out)
    assert {"task", "feasible", "violations", "peaks", "solve_time_s"} <= set(report)
    assert report["feasible"] is True and report["violations"] == []
    assert set(report["peaks"]["joint_torque_Nm"]) == {"shoulder", "elbow"}
    assert len(report["peaks"]["line_pressure_Pa"]) == 4 and len(report["peaks"]["clutch_torque_Nm"]) == 4
    assert all(p >= 50e3 - 1e-6 for p in report["peaks"]["line_pressure_Pa"])  # never below preload
    load = report["wearer_load"]
    assert {"right_hip_Z", "left_knee_Z", "right_ankle_Z", "middle_lumbar_Z"} <= set(load["joints"])
    weight_N = 2.7 * 9.81
    assert load["mount_wrench_at_peak_force"]["force_N"][2] < -weight_N * 0.9  # the wearer carries the arm
    assert set(report["tracking"]["controllers"]) == {"open_loop", "force_pi", "pressure_pi"}
    for name in (
        "plan.json",
        "joint_torques.png",
        "contact_force.png",
        "allocation.png",
        "scene.html",
        "wearer_load.png",
        "tracking.png",
    ):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert json.loads((tmp_path / "plan.json").read_text())["task"] == "light_panel_hold"


def test_plan_infeasible_exit_1_with_reasons():
    rc, out, _ = run(["plan", str(tasks_dir() / "heavy_panel_friction.toml"), "--json"])
    assert rc == 1
    report = json.loads(out)
    assert report["feasible"] is False
    (v,) = [v for v in report["violations"] if v["limit"] == "friction"]
    assert v["value"] > v["bound"] and v["time_s"] is not None


def test_check_exit_codes(tmp_path):
    shutil.copy(tasks_dir() / "reach_too_fast.toml", tmp_path / "a_ok.toml")
    wrong = (tasks_dir() / "reach_too_fast.toml").read_text().replace('limits = ["joint_velocity"]', "")
    (tmp_path / "b_wrong.toml").write_text(wrong.replace("feasible = false", "feasible = true"))
    rc, out, err = run(["check", str(tmp_path)])
    assert rc == 1 and "MISMATCH" in out and "1/2 tasks match" in out
    assert "[1/2] a_ok.toml" in err
    (tmp_path / "c_bad.toml").write_bytes(b"\xff not toml")
    rc, out, _ = run(["check", str(tmp_path)])
    assert rc == 2 and "INVALID" in out and "1/3 tasks match" in out
