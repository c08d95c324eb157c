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
