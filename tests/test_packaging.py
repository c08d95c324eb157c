"""The built wheel carries the robot and task files; the CLI entry points run."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed_wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = out.glob("srl_planner-*.whl")
    site = out / "site"
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)
    return site


def test_wheel_contains_data(installed_wheel):
    assert (installed_wheel / "srl_planner" / "robots" / "srl_2dof.urdf").is_file()
    assert (installed_wheel / "srl_planner" / "robots" / "srl_2dof.toml").is_file()
    assert list((installed_wheel / "srl_planner" / "tasks").glob("*.toml"))


def test_installed_package_finds_its_files_outside_the_checkout(installed_wheel, tmp_path):
    code = (
        "import srl_planner, pathlib;"
        "from srl_planner.core.resources import robots_dir, tasks_dir;"
        "from srl_planner import Arm;"
        "a = Arm.default();"
        "print(pathlib.Path(srl_planner.__file__).parent, robots_dir(), tasks_dir(), a.mass_kg)"
    )
    env = {**os.environ, "PYTHONPATH": str(installed_wheel)}
    res = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, check=True
    )
    pkg, robots, tasks, mass = res.stdout.split()
    assert Path(pkg) == installed_wheel / "srl_planner"
    assert Path(robots) == installed_wheel / "srl_planner" / "robots"
    assert Path(tasks) == installed_wheel / "srl_planner" / "tasks"
    assert float(mass) == pytest.approx(2.7)


def test_cli_help_and_bad_command():
    exe = Path(sys.executable).with_name("srl-plan")
    res = subprocess.run([str(exe), "--help"], capture_output=True, text=True)
    assert res.returncode == 0 and "demo" in res.stdout
    res = subprocess.run([str(exe), "no-such-command"], capture_output=True, text=True)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
