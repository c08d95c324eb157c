"""Task keys of the MPC and the unplanned wearer motion: controller = "mpc", [mpc], motion = "random"."""

import tomllib

import pytest

from srl_planner import TaskError
from srl_planner.core.resources import tasks_dir
from srl_planner.mpc import MpcOptions
from srl_planner.tasks import Controller, ExtraController, parse_task

PANEL = tasks_dir() / "panel_hold_drilling.toml"


def base() -> dict:
    return tomllib.loads(PANEL.read_text())


def test_mpc_controller_with_options():
    d = base()
    d["controller"] = "mpc"
    d["mpc"] = {"horizon_s": 0.3, "knots": 30, "rate_Hz": 150.0}
    t = parse_task(d, "x.toml")
    assert t.controller is ExtraController.MPC
    assert t.mpc == MpcOptions(horizon_s=0.3, knots=30, rate_Hz=150.0)


def test_mpc_controller_defaults_and_other_controllers_have_no_options():
    d = base()
    d["controller"] = "mpc"
    assert parse_task(d).mpc == MpcOptions()
    t = parse_task(base())
    assert t.controller is Controller.FORCE_PI and t.mpc is None


def test_random_motion_keys():
    d = base()
    d["wearer"].update(motion="random", random_rms_m=[0.004, 0.001], random_seed=12)
    w = parse_task(d).wearer
    assert w.motion == "random" and w.random_rms_m == (0.004, 0.001) and w.random_seed == 12
    assert w.sway_amplitude_m == 0.01  # the planned sway stays
    d = base()
    d["wearer"] = {"wall_distance_m": 0.55, "motion": "random"}
    w = parse_task(d).wearer
    assert w.random_rms_m == (0.005, 0.002) and w.random_seed == 0 and w.sway_amplitude_m == 0.0


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d.update(mpc={"knots": 20}), r"x\.toml: mpc: not allowed unless controller = \"mpc\""),
        (lambda d: d.update(controller="mpc", mpc={"knots": 20.5}), r"mpc\.knots: expected an integer in \[2, 60\]"),
        (lambda d: d.update(controller="mpc", mpc={"knots": 1}), r"mpc\.knots: expected an integer in \[2, 60\]"),
        (lambda d: d.update(controller="mpc", mpc={"horizon_s": 5.0}), r"mpc\.horizon_s: value 5 is outside"),
        (
            lambda d: d.update(controller="mpc", mpc={"horizon_s": 0.02, "knots": 60}),
            r"mpc\.knots: 60 knots over the 0\.02 s horizon are 0\.333 ms apart, closer than the 1\.5 kHz control"
            r" tick; allowed: at most 30 for this horizon_s",
        ),
        (lambda d: d.update(controller="mpc", mpc={"rate_Hz": 0.0}), r"mpc\.rate_Hz: value 0 is outside"),
        (lambda d: d.update(controller="mpc", mpc={"solver": "x"}), r"mpc\.solver: unknown key"),
        (lambda d: d["wearer"].update(random_seed=3), r"wearer\.random_seed: not allowed unless motion = \"random\""),
        (
            lambda d: d["wearer"].update(motion="random", random_rms_m=[0.1, 0.0]),
            r"wearer\.random_rms_m: expected two numbers \(forward, up\) in \[0, 0\.05\] m",
        ),
        (
            lambda d: d["wearer"].update(motion="random", random_rms_m=0.005),
            r"wearer\.random_rms_m: expected two numbers",
        ),
        (lambda d: d["wearer"].update(motion="random", random_seed=-1), r"wearer\.random_seed: expected an integer"),
        (lambda d: d["wearer"].update(motion="jog"), r"wearer\.motion: 'jog' is not one of 'still', 'sway', 'random'"),
    ],
)
def test_bad_keys_are_named(mutate, match):
    d = base()
    mutate(d)
    with pytest.raises(TaskError, match=match):
        parse_task(d, "x.toml")


def test_the_shipped_mpc_task_asks_for_the_mpc_and_the_unplanned_motion():
    from srl_planner.mpc import RandomPelvisMotion
    from srl_planner.pipeline import _tracking_extras
    from srl_planner.tasks import load_task

    task = load_task(tasks_dir() / "panel_hold_mpc_random.toml")
    extras = _tracking_extras(task)
    assert extras["mpc"] == MpcOptions(horizon_s=0.2, knots=20, rate_Hz=100.0)
    assert extras["unplanned_motion"] == RandomPelvisMotion(rms_m=(0.005, 0.002), seed=0)
    assert _tracking_extras(load_task(PANEL)) == {}


def test_tracking_report_has_the_mpc_with_the_keys_of_the_other_controllers(arm, monkeypatch):
    import json

    from srl_planner.wearer import tracking

    # only open loop and the MPC run here: skip the bench PI tuning (seconds) the setup does for the PIs
    monkeypatch.setattr(tracking, "arm_gains", lambda loops, params, **options: {})

    import numpy as np

    from srl_planner.core.controllers import Controller
    from srl_planner.mpc import RandomPelvisMotion
    from srl_planner.planning.trajectory import Trajectory

    q = arm.inverse_kinematics((0.43, 0.144))[0].q
    t = np.arange(0.0, 0.805, 0.01)
    n = t.size
    force = np.outer(np.clip(t / 0.2, 0.0, 1.0) * 23.0, (1.0, 0.0))  # press over 0.2 s, then hold
    plan = Trajectory(
        t=t,
        q=np.tile(q, (n, 1)),
        v=np.zeros((n, 2)),
        a=np.zeros((n, 2)),
        tau=np.array([arm.static_torques(q, f) for f in force]),
        force_on_env=force,
        phase=np.where(t < 0.2, "press", "hold").astype(object),
        mount_offset=np.zeros((n, 2)),
        mount_acceleration=np.zeros((n, 2)),
    )
    report = tracking.tracking_report(
        arm,
        plan,
        controllers=(Controller.OPEN_LOOP,),
        selected="mpc",
        mpc=MpcOptions(),
        unplanned_motion=RandomPelvisMotion(seed=1),
    )
    doc = json.loads(json.dumps(report.to_json()))
    assert doc["selected"] == "mpc" and doc["unplanned_motion"]["seed"] == 1
    mpc, open_loop = doc["controllers"]["mpc"], doc["controllers"]["open_loop"]
    assert set(mpc) >= set(open_loop)
    assert {"fallbacks", "solve_median_s", "solve_p99_s", "osqp_iterations_median"} <= set(mpc)
    assert mpc["solves"] > 50 and mpc["fallbacks"] >= 0
    assert report.result("mpc").run.controller == "mpc"


def test_mpc_options_keep_their_knots_a_control_tick_apart():
    from srl_planner.core.errors import InputError
    from srl_planner.mpc.options import most_knots

    assert most_knots(0.02) == 30 and most_knots(0.2) == 60 and most_knots(0.04) == 60
    assert MpcOptions(horizon_s=0.02, knots=30).dt_s == pytest.approx(1.0 / 1500.0)
    with pytest.raises(InputError, match=r"mpc\.knots = 31 .* at most 30 knots for this horizon"):
        MpcOptions(horizon_s=0.02, knots=31)
