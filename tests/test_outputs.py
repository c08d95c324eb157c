"""Output folders: atomic files, symlinks never followed, stale outputs removed, one writer at a time."""

import fcntl
import json
import os
import subprocess
import sys
import textwrap
import time

import pytest

from srl_planner.core.errors import OutputError
from srl_planner.report.outputs import LOCK_NAME, MANIFEST_NAME, OutputDir, write_file_atomic


def _write_run(folder, files: dict[str, str], **kwargs) -> OutputDir:
    out = OutputDir(folder, **kwargs).prepare()
    with out.writing() as staging:
        for name, text in files.items():
            staging.write(name, name, text)
    return out


def test_symlinks_in_the_folder_are_replaced_never_followed(tmp_path):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    outside = tmp_path / "outside.txt"
    outside.write_text("keep me")
    (out_dir / "plan.json").symlink_to(outside)
    (out_dir / "trajectory.csv").symlink_to("../outside.txt")
    _write_run(out_dir, {"plan.json": "{}", "trajectory.csv": "t_s\n"})
    assert outside.read_text() == "keep me"
    for name, text in (("plan.json", "{}"), ("trajectory.csv", "t_s\n")):
        assert not (out_dir / name).is_symlink() and (out_dir / name).read_text() == text


def test_write_file_atomic_replaces_a_symlink(tmp_path):
    target = tmp_path / "target.json"
    target.write_text("old")
    link = tmp_path / "golden.json"
    link.symlink_to(target)
    write_file_atomic(link, "new")
    assert target.read_text() == "old" and not link.is_symlink() and link.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["golden.json", "target.json"]  # no temporary left
    with pytest.raises(OutputError, match="is a folder"):
        write_file_atomic(tmp_path, "x")


def test_stale_outputs_of_earlier_runs_are_removed(tmp_path):
    outside = tmp_path / "outside.png"
    outside.write_text("not an output")
    out_dir = tmp_path / "out"
    _write_run(out_dir, {"plan.json": "1", "tracking.png": "1", "wearer_load.png": "1", "custom.txt": "1"})
    (out_dir / "scene.html").write_text("a known output name from an older version")
    (out_dir / "notes.txt").write_text("the user's own file")
    os.remove(out_dir / "wearer_load.png")
    (out_dir / "wearer_load.png").symlink_to(outside)  # a stale link is removed, not its target
    out = _write_run(out_dir, {"plan.json": "2", "trajectory.csv": "2"})
    names = sorted(p.name for p in out_dir.iterdir() if not p.name.startswith("."))
    assert names == ["notes.txt", "plan.json", "trajectory.csv"]
    assert outside.read_text() == "not an output"
    manifest = json.loads((out_dir / MANIFEST_NAME).read_text())
    assert manifest["files"] == ["plan.json", "trajectory.csv"] and manifest["command"] == "plan"
    assert set(out.written) == {"plan.json", "trajectory.csv"}
    assert [p.name for p in out_dir.iterdir() if p.name.startswith(".srl-plan-staging")] == []


def test_a_failed_run_leaves_the_previous_outputs(tmp_path):
    _write_run(tmp_path, {"plan.json": "old", "tracking.png": "old"})
    out = OutputDir(tmp_path).prepare()
    with pytest.raises(RuntimeError, match="plot failed"), out.writing() as staging:
        staging.write("json", "plan.json", "new")
        raise RuntimeError("plot failed")
    assert (tmp_path / "plan.json").read_text() == "old" and (tmp_path / "tracking.png").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".srl-plan-staging")] == []


def test_output_names_are_plain_file_names(tmp_path):
    out = OutputDir(tmp_path).prepare()
    for bad in ("../escape.json", "sub/plan.json", ".hidden", ""):
        with pytest.raises(OutputError, match="plain file name"), out.writing() as staging:
            staging.write("x", bad, "x")
    assert not (tmp_path.parent / "escape.json").exists()


def test_a_folder_where_an_output_goes_is_refused(tmp_path):
    (tmp_path / "plan.json").mkdir()
    with pytest.raises(OutputError, match="plan.json is a folder"):
        _write_run(tmp_path, {"plan.json": "x"})


def test_a_held_lock_times_out_with_a_clear_message(tmp_path):
    out = OutputDir(tmp_path, lock_timeout_s=0.3).prepare()
    fd = os.open(tmp_path / LOCK_NAME, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        waited = []
        out.on_wait = waited.append
        start = time.monotonic()
        with pytest.raises(OutputError, match="another srl-plan run is still writing into this folder"):
            with out.writing() as staging:
                staging.write("json", "plan.json", "x")
        assert time.monotonic() - start >= 0.3 and waited and "waiting for another srl-plan run" in waited[0]
    finally:
        os.close(fd)
    assert not (tmp_path / "plan.json").exists()


WRITER = textwrap.dedent(
    """
    import sys, time
    from srl_planner.report.outputs import OutputDir
    folder, run, names = sys.argv[1], sys.argv[2], sys.argv[3].split(",")
    out = OutputDir(folder, on_wait=lambda m: print("waited", flush=True)).prepare()
    print("ready", flush=True)
    sys.stdin.readline()  # both processes start writing together
    with out.writing() as staging:
        for name in names:
            staging.write(name, name, run)
            time.sleep(0.3)
    print("done", time.monotonic(), flush=True)
    """
)


def test_two_concurrent_runs_into_one_folder_never_mix(tmp_path):
    specs = [("A", "plan.json,tracking.png,wearer_load.png"), ("B", "plan.json,trajectory.csv")]
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", WRITER, str(tmp_path), run, names],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for run, names in specs
    ]
    for p in procs:
        assert p.stdout.readline().strip() == "ready", p.stderr.read()
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    outputs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outputs
    assert sum("waited" in out for out, _ in outputs) == 1  # exactly one run waited for the other
    finished = {run: float(out.split("done")[1]) for (run, _), (out, _) in zip(specs, outputs, strict=True)}
    last = max(finished, key=finished.get)
    expected = dict(specs)[last].split(",")
    names = sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("."))
    assert names == sorted(expected)  # only the last run's files: none of the first run's are left
    assert {(tmp_path / n).read_text() for n in names} == {last}  # and all of them from the last run
    assert json.loads((tmp_path / MANIFEST_NAME).read_text())["files"] == sorted(expected)


def _drawings(log):
    """Four drawings that record the process they ran in; ``"boom"`` raises."""

    def drawing(text):
        def draw(path):
            if text == "boom":
                raise RuntimeError("boom drawn")
            path.write_text(f"{text} {os.getpid()}")

        return draw

    return [(role, f"{role}.txt", drawing(role)) for role in log]


@pytest.mark.parametrize("workers", ["1", "2"])
def test_report_files_are_drawn_side_by_side_and_listed_in_order(tmp_path, monkeypatch, workers):
    from srl_planner.report.writing import draw_side_by_side

    monkeypatch.setenv("SRL_WORKERS", workers)
    roles = ["scene", "joint_torques", "tracking", "contact_force"]
    drawn = draw_side_by_side(_drawings(roles), tmp_path)
    assert list(drawn) == roles and all(drawn[r] == tmp_path / f"{r}.txt" for r in roles)
    text = {r: drawn[r].read_text().split() for r in roles}
    assert all(text[r][0] == r for r in roles)
    here = str(os.getpid())
    if workers == "1":  # no fork: all drawn here
        assert all(text[r][1] == here for r in roles)
    else:  # the costliest drawing (the scene) and the one that fits with it here, the next (joint torques) apart
        assert text["scene"][1] == here and text["joint_torques"][1] != here
        assert {text[r][1] for r in roles} == {here, text["joint_torques"][1]}


@pytest.mark.parametrize("failing", ["scene", "joint_torques"])
def test_a_report_drawing_that_fails_fails_the_report(tmp_path, monkeypatch, failing):
    """The scene is drawn in this process, the joint torques in the forked child: either one's exception is
    raised here."""
    from srl_planner.report.writing import draw_side_by_side

    monkeypatch.setenv("SRL_WORKERS", "2")
    boom = _drawings(["boom"])[0][2]
    drawings = [(r, n, boom if r == failing else d) for r, n, d in _drawings(["scene", "joint_torques"])]
    with pytest.raises(RuntimeError, match="boom drawn"):
        draw_side_by_side(drawings, tmp_path)


def test_a_manifest_never_removes_a_file_the_run_it_lists_did_not_write(tmp_path):
    """A forged (or stale) manifest listing the user's notes and the task being planned removes neither; a file
    an earlier run wrote under another name, still as it wrote it, goes; the same name changed since stays."""
    out_dir = tmp_path / "out"
    _write_run(out_dir, {"custom.txt": "mine", "other.txt": "mine too"})
    (out_dir / "other.txt").write_text("edited by the user since")
    (out_dir / "notes.txt").write_text("the user's notes")
    (out_dir / "task.toml").write_text("[task]")
    manifest = json.loads((out_dir / MANIFEST_NAME).read_text())
    assert set(manifest["sha256"]) == {"custom.txt", "other.txt"}
    manifest["files"] += ["notes.txt", "task.toml"]  # listed, with no digest of theirs
    manifest["sha256"]["task.toml"] = "0" * 64  # or a wrong one
    (out_dir / MANIFEST_NAME).write_text(json.dumps(manifest))
    _write_run(out_dir, {"plan.json": "{}"})
    names = sorted(p.name for p in out_dir.iterdir() if not p.name.startswith("."))
    assert names == ["notes.txt", "other.txt", "plan.json", "task.toml"]


def test_drawn_in_place_files_replace_a_symlink_and_a_failure_leaves_no_private_folder(tmp_path, monkeypatch):
    """The plots are drawn into a private folder and moved into place; when a drawing fails in this process while
    the forked child still draws (as when SIGTERM stops the command), the private folder goes with it."""
    from srl_planner.report.writing import draw_in_place

    monkeypatch.setenv("SRL_WORKERS", "2")
    outside = tmp_path / "outside.png"
    outside.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    (out / "joint_torques.txt").symlink_to(outside)
    (out / "notes.txt").write_text("the user's")
    placed = draw_in_place(_drawings(["scene", "joint_torques"]), out)
    assert placed == {"scene": out / "scene.txt", "joint_torques": out / "joint_torques.txt"}
    assert not (out / "joint_torques.txt").is_symlink() and outside.read_text() == "keep me"

    def slow(path):
        time.sleep(1.0)
        path.write_text("late")

    boom = _drawings(["boom"])[0][2]
    with pytest.raises(RuntimeError, match="boom drawn"):
        draw_in_place([("scene", "scene.txt", boom), ("joint_torques", "slow.txt", slow)], out)
    assert sorted(p.name for p in out.iterdir()) == ["joint_torques.txt", "notes.txt", "scene.txt"]
