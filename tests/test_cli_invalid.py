"""Invalid task files: exit 2 and a one-line message, never a traceback (fuzzed with hypothesis)."""

import contextlib
import copy
import io
import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from srl_planner.cli import main
from srl_planner.core.resources import tasks_dir

BASE = tomllib.loads((tasks_dir() / "panel_hold_drilling.toml").read_text())
REQUIRED = [
    ("name",),
    ("wearer",),
    ("wearer", "wall_distance_m"),
    ("wearer", "motion"),
    ("contact",),
    ("contact", "height_m"),
    ("contact", "friction"),
    ("phase",),
    ("expect", "feasible"),  # [expect] itself is optional (plan, view, optimise); its verdict is not
    ("phase", 0, "kind"),
    ("phase", 1, "duration_s"),
    ("phase", 2, "force_N"),
    ("wearer", "sway_frequency_Hz"),
]
NUMERIC = [
    ("wearer", "wall_distance_m"),
    ("wearer", "sway_amplitude_m"),
    ("wearer", "sway_frequency_Hz"),
    ("contact", "height_m"),
    ("contact", "friction"),
    ("contact", "panel_mass_kg"),
    ("phase", 0, "duration_s"),
    ("phase", 1, "duration_s"),
    ("phase", 1, "force_N"),
    ("phase", 3, "duration_s"),
]
TABLES = [(), ("wearer",), ("contact",), ("expect",), ("phase", 0), ("phase", 2)]


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def dump(doc: dict) -> str:
    lines = []
    for k, v in doc.items():
        if not isinstance(v, dict) and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v)):
            lines.append(f"{k} = {toml_value(v)}")
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                lines.append(f"[[{k}]]")
                lines += [f"{kk} = {toml_value(vv)}" for kk, vv in item.items()]
    return "\n".join(lines) + "\n"


def get_parent(doc, path):
    node = doc
    for p in path[:-1]:
        node = node[p]
    return node, path[-1]


@st.composite
def invalid_documents(draw):
    doc = copy.deepcopy(BASE)
    kind = draw(
        st.sampled_from(
            ["missing", "wrong_type", "nan", "negative_duration", "unknown_kind", "unknown_key", "out_of_range"]
        )
    )
    if kind == "missing":
        parent, key = get_parent(doc, draw(st.sampled_from(REQUIRED)))
        del parent[key]
    elif kind == "wrong_type":
        parent, key = get_parent(doc, draw(st.sampled_from(NUMERIC)))
        parent[key] = draw(st.one_of(st.text(max_size=5), st.booleans(), st.lists(st.integers(), max_size=2)))
    elif kind == "nan":
        parent, key = get_parent(doc, draw(st.sampled_from(NUMERIC)))
        parent[key] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
    elif kind == "negative_duration":
        i = draw(st.integers(0, len(doc["phase"]) - 1))
        doc["phase"][i]["duration_s"] = draw(st.floats(max_value=0.0, allow_nan=False, allow_infinity=False))
    elif kind == "unknown_kind":
        i = draw(st.integers(0, len(doc["phase"]) - 1))
        doc["phase"][i]["kind"] = draw(
            st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=10).filter(
                lambda s: s not in ("reach", "press", "hold", "stroke", "release")
            )
        )
    elif kind == "unknown_key":
        path = draw(st.sampled_from(TABLES))
        node = doc
        for p in path:
            node = node[p]
        node[draw(st.from_regex(r"zz[a-z_]{0,8}", fullmatch=True))] = 1.0
    else:
        parent, key = get_parent(doc, draw(st.sampled_from(NUMERIC)))
        parent[key] = draw(st.sampled_from([-1.0, 1e6, -1e-3]))
    return dump(doc).encode()


def run_cli(path: Path) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["plan", str(path)])
    return rc, err.getvalue()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(content=st.one_of(invalid_documents(), st.binary(max_size=200)))
def test_fuzzed_invalid_files_exit_2_with_one_line(tmp_path, content):
    path = tmp_path / "fuzz.toml"
    path.write_bytes(content)
    rc, err = run_cli(path)
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert str(path) in lines[0]


@pytest.mark.parametrize("content", [b"\x89PNG\r\n\x1a\n\x00\x00", b"name = 'x'\n", dump({**BASE, "name": 3}).encode()])
def test_real_process_exit_code_and_stderr(tmp_path, content):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    exe = Path(sys.executable).with_name("srl-plan")
    res = subprocess.run([str(exe), "plan", str(path)], capture_output=True, text=True)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert res.stdout == ""


def test_missing_task_file_exit_2(tmp_path):
    rc, err = run_cli(tmp_path / "nope.toml")
    assert rc == 2 and "file not found" in err


def test_unmutated_dump_is_a_valid_task():
    # The fuzz corpus starts from a valid document: each failure comes from its mutation.
    from srl_planner.tasks import parse_task

    assert parse_task(tomllib.loads(dump(BASE))).name == "panel_hold_drilling"


KEYS = [(), ("wearer",), ("contact",), ("phase", 0), ("phase", 1), ("expect",)]


@st.composite
def misspelt_documents(draw):
    """A valid document with one key misspelt by one edit (a swap, a drop, a doubled or changed letter)."""
    doc = copy.deepcopy(BASE)
    path = draw(st.sampled_from(KEYS))
    node = doc
    for p in path:
        node = node[p]
    key = draw(st.sampled_from(sorted(k for k in node if len(k) >= 4)))
    i = draw(st.integers(1, len(key) - 2))
    edit = draw(st.sampled_from(["swap", "drop", "double", "change"]))
    if edit == "swap":
        wrong = key[:i] + key[i + 1] + key[i] + key[i + 2 :]
    elif edit == "drop":
        wrong = key[:i] + key[i + 1 :]
    elif edit == "double":
        wrong = key[:i] + key[i] + key[i:]
    else:
        wrong = key[:i] + ("x" if key[i] != "x" else "y") + key[i + 1 :]
    if wrong == key or wrong in node:
        wrong = key + "x"
    node[wrong] = node.pop(key)
    where = f"phase[{path[1]}]" if path[:1] == ("phase",) else ".".join(path)
    return dump(doc), (f"{where}.{wrong}" if where else wrong), key


@settings(max_examples=120, deadline=None)
@given(case=misspelt_documents())
def test_a_misspelt_key_is_named_with_the_closest_valid_key(case):
    from srl_planner.core.errors import TaskError
    from srl_planner.tasks import parse_task

    text, shown, key = case
    with pytest.raises(TaskError) as info:
        parse_task(tomllib.loads(text), file="t.toml")
    assert str(info.value) == f"t.toml: {shown}: unknown key; did you mean {key!r}?"


@pytest.mark.parametrize(
    "variable, value, rule",
    [
        ("SRL_WORKERS", "0", "must be an integer >= 1"),
        ("SRL_WORKERS", "two", "must be an integer >= 1"),
        ("SRL_CACHE_MAX_MB", "0", "must be a size in MiB > 0"),
        ("SRL_CACHE_MAX_MB", "lots", "must be a size in MiB > 0"),
    ],
)
def test_a_bad_environment_setting_is_refused_before_any_work(monkeypatch, variable, value, rule):
    """``$SRL_WORKERS`` and ``$SRL_CACHE_MAX_MB`` are checked before the task is even read: one line, exit 2."""
    monkeypatch.setenv(variable, value)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["plan", "no-such-task.toml"])
    assert code == 2
    line = err.getvalue()
    assert line.count("\n") == 1 and f"${variable} = '{value}' {rule}" in line


@pytest.mark.parametrize("below", ["", "sub"])
def test_a_cache_folder_that_names_a_file_is_refused_before_any_work(monkeypatch, tmp_path, below):
    """``$SRL_CACHE`` naming a file (or a folder under one) would turn the disk cache off unsaid: one line, exit 2."""
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    folder = blocker / below if below else blocker
    monkeypatch.setenv("SRL_CACHE", str(folder))
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["plan", "no-such-task.toml"])
    assert code == 2
    line = err.getvalue()
    shown = "it" if not below else str(blocker)
    assert line.count("\n") == 1 and f"$SRL_CACHE = '{folder}'" in line
    assert f"cannot be the cache folder: {shown} is a file, not a folder" in line
    monkeypatch.setenv("SRL_CACHE", "off")  # off: no folder is used, nothing to refuse
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["plan", "no-such-task.toml"]) == 2
    assert "no-such-task.toml" in err.getvalue() and "cache folder" not in err.getvalue()  # the task file's error


def test_a_task_description_prints_as_one_line_never_a_terminal_escape(tmp_path, capsys):
    """A description holding a newline, a carriage return and ANSI colour codes cannot forge a verdict line."""
    from srl_planner.tasks import task_files

    source = next(p for p in task_files() if p.name == "reach_too_fast.toml").read_text()
    forged = 'description = "line1\\nTask reach_too_fast: FEASIBLE\\r\\u001b[31mred\\u001b[0m"'
    text = "\n".join(forged if line.startswith("description") else line for line in source.splitlines())
    task = tmp_path / "reach_too_fast.toml"
    task.write_text(text + "\n")
    assert main(["plan", str(task), "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\r" not in out
    assert out.splitlines()[1] == "  line1\\nTask reach_too_fast: FEASIBLE\\r\\x1b[31mred\\x1b[0m"


@pytest.mark.parametrize(
    "argv, shown",
    [
        (["plan", "t.toml", "--out", ""], "--out '': an empty path; give a folder"),
        (["plan", "t.toml", "--params", ""], "--params '': an empty path; give a file"),
        (["demo", "--out", ""], "--out '': an empty path; give a folder"),
        (["actuator", "--line", ""], "--line '': an empty path; give a file"),
        (["check", "--write-golden", ""], "--write-golden '': an empty path; give a file"),
    ],
)
def test_an_empty_path_option_is_refused_not_ignored(argv, shown):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(argv) == 2
    assert err.getvalue().count("\n") == 1 and shown in err.getvalue()


def test_a_value_table_error_in_a_line_file_names_the_file_once(tmp_path):
    from srl_planner.actuation.line_file import load_line_file
    from srl_planner.core.errors import ParameterError

    line = tmp_path / "novalue.toml"
    line.write_text('[line]\nk2_N_m = {source = "paper"}\n')
    with pytest.raises(ParameterError) as info:
        load_line_file(line)
    assert str(info.value) == f"{line}: line.k2_N_m: missing 'value'"


def test_a_parameter_file_without_a_panel_stiffness_is_named_for_the_arm(tmp_path):
    """k3 = 0 is a bench load (no static force) but no panel for the arm: the file and the key, not an inner name."""
    from srl_planner.core.errors import ParameterError
    from srl_planner.core.params import load_params
    from srl_planner.core.resources import robots_dir
    from srl_planner.simulation.contact import WallContact

    text = (robots_dir() / "srl_2dof.toml").read_text().replace("k3_N_m = { value = 12000.0", "k3_N_m = { value = 0.0")
    params_file = tmp_path / "k3.toml"
    params_file.write_text(text)
    params = load_params(params_file)
    assert params.test_load.k3_N_m == 0.0
    with pytest.raises(ParameterError, match=r"k3\.toml: test_load\.k3_N_m: k3_N_m = 0\.0 N/m: the arm's panel"):
        WallContact.from_params(params)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda P, plan: P(planner_options={"foo": 1}), r"Pipeline: unknown planner option 'foo'; allowed: knots_per"),
        (lambda P, plan: P(planner_options=[1]), r"Pipeline: planner_options must be a mapping, got list"),
        (lambda P, plan: P(5), r"Pipeline: params must be SrlParams or a parameter file path, got int"),
        (lambda P, plan: P().plan("x.toml"), r"Pipeline\.plan: task must be a Task .*load_task.*got str"),
        (lambda P, plan: plan(None), r"plan_task: task must be a Task or a task file path, got NoneType"),
        (lambda P, plan: plan({}), r"plan_task: task must be a Task or a task file path, got dict"),
    ],
)
def test_the_python_api_refuses_wrong_arguments_with_an_input_error(call, match):
    from srl_planner.core.errors import InputError
    from srl_planner.pipeline import Pipeline, plan_task

    with pytest.raises(InputError, match=match):
        call(Pipeline, plan_task)


def test_a_pipeline_takes_a_parameter_file_path():
    from srl_planner.core.resources import robots_dir
    from srl_planner.pipeline import Pipeline

    path = robots_dir() / "srl_2dof.toml"
    assert Pipeline(str(path)).params == Pipeline(path).params == Pipeline().params


@pytest.mark.parametrize(
    "golden, shown",
    [
        ({"light_panel_hold": 3}, "light_panel_hold: expected an object of peak values, got int"),
        ({"light_panel_hold": {"joint_torque_Nm": 3}}, "light_panel_hold.joint_torque_Nm: expected a list or an"),
    ],
)
def test_a_golden_file_of_the_wrong_layout_is_refused_before_any_task_is_planned(tmp_path, monkeypatch, golden, shown):
    from srl_planner.commands import check

    monkeypatch.setattr(check, "check_tasks", lambda *a, **k: pytest.fail("planned before the golden file was read"))
    path = tmp_path / "golden.json"
    path.write_text(json.dumps(golden))
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["check", "--golden", str(path)]) == 2
    assert err.getvalue().count("\n") == 1 and f"{path}: {shown}" in err.getvalue()


@pytest.mark.parametrize(
    "option, value, shown",
    [
        ("--wall-distance-m", "0.1", "--wall-distance-m 0.1 is outside the allowed range (0.121, 3] m"),
        ("--force-N", "1e308", "--force-N 1e+308 is outside the allowed range (0, 500] N"),
        ("--height-m", "nan", "--height-m nan is outside the allowed range (0, 2.5] m"),
    ],
)
def test_demo_options_have_the_task_files_ranges(option, value, shown):
    """The wall behind the shoulder axis, a 1e308 N force: refused as a task file refuses them, in one short line."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        assert main(["demo", "--statics-only", option, value]) == 2
    line = err.getvalue()
    assert line.count("\n") == 1 and shown in line and len(line) < 120
