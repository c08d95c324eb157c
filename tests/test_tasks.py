"""Task files: schema validation with errors naming file, key path and allowed values."""

import copy
import math
import tomllib

import pytest

from srl_planner import TaskError
from srl_planner.core.limits import Limit
from srl_planner.core.resources import tasks_dir
from srl_planner.tasks import Controller, PhaseKind, load_task, parse_task, task_files

PANEL = tasks_dir() / "panel_hold_drilling.toml"


def base() -> dict:
    return tomllib.loads(PANEL.read_text())


def test_library_loads_and_has_expectations():
    files = task_files()
    assert len(files) >= 8
    tasks = [load_task(f) for f in files]
    # Three feasible since the links are kept out of the wall over the whole motion: press_high_wall's
    # every motion crosses its wall, grind_knee_height's return to the folded rest is too fast for the elbow.
    assert sum(t.expect.feasible for t in tasks) >= 3
    assert sum(not t.expect.feasible for t in tasks) >= 4
    for t in tasks:
        assert t.name == t.file.rsplit("/", 1)[-1].removesuffix(".toml")
        assert t.expect.feasible or t.expect.limits


def test_panel_task_fields():
    t = load_task(PANEL)
    assert t.wearer.wall_distance_m == 0.55 and t.wearer.motion == "sway"
    assert [p.kind for p in t.phases] == [
        PhaseKind.REACH,
        PhaseKind.PRESS,
        PhaseKind.HOLD,
        PhaseKind.RELEASE,
    ]
    assert t.phases[2].force_N == 23.0
    assert t.controller is Controller.FORCE_PI
    assert t.duration_s == pytest.approx(7.3)


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d["phase"][2].update(force_N=30.0), r"phase\[2\]\.force_N: hold keeps the contact force"),
        (lambda d: d["phase"][1].update(duration_s=-1.0), r"phase\[1\]\.duration_s: value -1 .*\[0\.01, 60\]"),
        (lambda d: d["phase"][1].update(kind="jump"), r"phase\[1\]\.kind: 'jump' is not one of 'reach', 'press'"),
        (lambda d: d["phase"][0].update(force_N=3.0), r"phase\[0\]\.force_N: not allowed in a reach phase"),
        (lambda d: d["wearer"].update(wall_distance_m=math.nan), r"wearer\.wall_distance_m: value nan is not finite"),
        (lambda d: d["wearer"].update(wall_distance_m="far"), r"wearer\.wall_distance_m: expected a number"),
        (lambda d: d["contact"].pop("height_m"), r"contact\.height_m: missing key"),
        (
            lambda d: d["contact"].update(colour="red"),
            r"contact\.colour: unknown key; allowed here: friction, height_m",
        ),
        (lambda d: d.update(controller="bang_bang"), r"controller: 'bang_bang' is not one of"),
        (lambda d: d["expect"].update(feasible="yes"), r"expect\.feasible: expected true or false"),
        (lambda d: d["expect"].update(limits=["torque"]), r"expect\.limits: 'torque' is not a limit name"),
        (lambda d: d["wearer"].update(motion="still"), r"wearer\.sway_amplitude_m: not allowed with motion"),
        (lambda d: d.pop("phase"), r"phase: missing key"),
        (
            lambda d: d["phase"].insert(0, {"kind": "hold", "duration_s": 1.0, "force_N": 1.0}),
            r"phase\[0\]\.kind: the first phase must be 'reach'",
        ),
        (lambda d: d.update(name="Bad Name!"), r"name: 'Bad Name!' does not match"),
        (
            lambda d: d["phase"].insert(3, {"kind": "press", "duration_s": 1.0, "force_N": 5.0}),
            r"phase\[3\]\.kind: 'press' is allowed only right after 'reach'",
        ),
        (
            lambda d: (
                d["contact"].update(panel_mass_kg=1.0),
                d["phase"].insert(3, {"kind": "stroke", "duration_s": 1.0, "force_N": 23.0, "to_height_m": 1.3}),
            ),
            r"contact\.panel_mass_kg: must be 0 in a task with a stroke",
        ),
        (lambda d: d["phase"][1].update(force_N=0.0), r"phase\[1\]\.force_N: value 0 is outside .*\(0, 500\]"),
    ],
)
def test_invalid_task_names_file_key_and_allowed_values(mutate, match):
    data = copy.deepcopy(base())
    mutate(data)
    with pytest.raises(TaskError, match=match) as info:
        parse_task(data, file="tasks/x.toml")
    message = str(info.value)
    assert message.startswith("tasks/x.toml: ")
    assert "\n" not in message


def test_unreadable_files(tmp_path):
    bad = tmp_path / "bytes.toml"
    bad.write_bytes(b"\x00\xff\xfe garbage")
    with pytest.raises(TaskError, match=r"bytes\.toml: not UTF-8"):
        load_task(bad)
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n[[phase]\n")
    with pytest.raises(TaskError, match=r"broken\.toml: not valid TOML"):
        load_task(broken)
    with pytest.raises(TaskError, match="file not found"):
        load_task(tmp_path / "missing.toml")


def test_expect_limits_parsed():
    t = load_task(tasks_dir() / "too_much_force.toml")
    assert not t.expect.feasible and t.expect.limits == (Limit.JOINT_TORQUE,)
