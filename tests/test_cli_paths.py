"""The newcomer's path: explore outside the repository, exit codes, the Dask extra, progress on stderr."""

import contextlib
import io
import itertools
import json
import sys

import pytest

from srl_planner.cli import main
from srl_planner.core.resources import tasks_dir


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def test_explore_outside_the_repository_uses_the_packaged_library(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no tasks/ folder here
    rc, out, err = run(
        [
            "explore",
            "--evaluator",
            "statics",
            "--workers",
            "1",
            "--json",
            "--vary",
            "arm.link1_length_m=0.45",
            "--quiet",
        ]
    )
    assert rc == 0, err
    doc = json.loads(out)
    library = sorted(p.stem for p in tasks_dir().glob("*.toml"))
    assert sorted(doc["tasks"]) == library
    assert all(not r["errors"] for r in doc["rows"])
    assert err == ""  # --quiet: nothing on stderr


def test_explore_missing_path_exits_2(tmp_path):
    rc, out, err = run(["explore", "/nonexistent", "--evaluator", "statics"])
    assert rc == 2 and out == ""
    assert err.strip() == "srl-plan explore: error: no such task file or folder: /nonexistent"
    rc, _, err = run(["explore", str(tmp_path), "--evaluator", "statics"])
    assert rc == 2 and "no task files (*.toml)" in err


def test_explore_exits_2_when_a_task_cannot_be_judged(tmp_path):
    (tmp_path / "broken.toml").write_text("name = \n")
    (tmp_path / "ok.toml").write_text((tasks_dir() / "light_panel_hold.toml").read_text())
    rc, out, err = run(
        [
            "explore",
            str(tmp_path),
            "--evaluator",
            "statics",
            "--workers",
            "1",
            "--vary",
            "arm.link1_length_m=0.45",
            "--quiet",
        ]
    )
    assert rc == 2
    assert "error: default: broken: " in out and "task evaluations failed" in err


def test_scheduler_without_dask_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if the [dask] extra were not installed
    rc, out, err = run(["explore", "--scheduler", "tcp://127.0.0.1:1", "--evaluator", "statics"])
    assert rc == 2 and out == ""
    assert err.strip().splitlines() == [
        "srl-plan explore: error: --scheduler needs Dask distributed, an optional dependency:"
        " pip install 'srl-planner[dask]'"
    ]


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_starts_at_zero_with_eta_on_a_terminal_only():
    from srl_planner.progress import progress_bar

    terminal = _Terminal()
    bar = progress_bar(3, desc="check", unit="task", stream=terminal)
    bar.refresh()
    assert "0/3" in terminal.getvalue()
    bar.update(1)
    bar.close()
    assert "1/3" in terminal.getvalue() and "<" in terminal.getvalue()  # elapsed<remaining
    pipe = io.StringIO()
    bar = progress_bar(3, desc="check", unit="task", stream=pipe)
    bar.update(3)
    bar.close()
    assert pipe.getvalue() == ""  # not a terminal: no bar
    quiet = _Terminal()
    bar = progress_bar(3, desc="check", unit="task", stream=quiet, quiet=True)
    bar.update(3)
    bar.close()
    assert quiet.getvalue() == ""


def test_stage_lines_report_slow_stages_only(monkeypatch):
    import srl_planner.progress as progress

    stream = io.StringIO()
    clock = itertools.chain([0.0, 0.2, 0.2, 3.4], itertools.repeat(9.0))
    monkeypatch.setattr(progress.time, "perf_counter", lambda: next(clock))
    stages = progress.Stages("plan", stream=stream)
    stages.start("loading")  # 0.0 -> 0.2 s: no time line
    stages.start("planning x (7.3 s, 730 intervals)")  # 0.2 -> 3.4 s
    stages.done()
    assert stream.getvalue().splitlines() == [
        "srl-plan plan: loading…",
        "srl-plan plan: planning x (7.3 s, 730 intervals)…",
        "srl-plan plan: planning x: 3.2 s",
    ]
    silent = io.StringIO()
    quiet = progress.Stages("plan", quiet=True, stream=silent)
    quiet.start("loading")
    quiet.done()
    assert silent.getvalue() == ""


@pytest.mark.parametrize("command", ["plan", "view", "optimise"])
def test_commands_accept_a_task_without_expect_and_refuse_it_when_too_long(tmp_path, command):
    text = (tasks_dir() / "panel_hold_drilling.toml").read_text().split("[expect]")[0]
    long = text.replace("duration_s = 5.0", "duration_s = 30.0")
    path = tmp_path / "no_expect_long.toml"
    path.write_text(long)
    extra = ["--plan"] if command == "optimise" else []
    rc, _, err = run([command, str(path), *extra])
    assert rc == 2 and "task needs 3230 intervals (32.3 s at 100 knots per second); at most 730" in err


def test_demo_refuses_an_unwritable_out_before_any_work(tmp_path):
    target = tmp_path / "a_file"
    target.write_text("not a folder")
    rc, out, err = run(["demo", "--out", str(target)])
    assert rc == 2
    assert "Statics" not in out  # refused before the statics, let alone the plan
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and str(target) in lines[0] and "Traceback" not in err


def test_check_of_a_folder_without_task_files_exits_2_not_all_match(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("not a task")
    assert main(["check", str(tmp_path), "-q"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"srl-plan check: error: no task files (*.toml) in {tmp_path}\n"


def test_a_folder_name_that_is_not_utf8_prints_under_a_strict_utf8_stdout(tmp_path):
    import os
    import subprocess
    from pathlib import Path

    out = os.fsencode(tmp_path) + b"/out\xff\xfe"  # bytes no UTF-8 decoder takes: a surrogate-escaped str
    exe = Path(sys.executable).with_name("srl-plan")
    task = str(tasks_dir() / "too_much_force.toml")
    env = {**os.environ, "PYTHONIOENCODING": "utf-8:strict"}  # as under an en_US.UTF-8 locale
    args = [str(exe), "explore", task, "--evaluator", "statics", "--workers", "1", "--no-progress", "--out"]
    res = subprocess.run([*args, os.fsdecode(out)], capture_output=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    assert b"wrote " + out + b"/explore.json" in res.stdout
    assert os.path.isfile(out + b"/explore.json")
