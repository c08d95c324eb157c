"""Docs that run: every script in examples/ and every Python block of README.md."""

import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


# One example runs as its own process, as a user runs it; the others run as ``__main__`` in this
# process (same script, same working folder, no arguments), which spares a Python start-up each.
STANDALONE = "allocate_torques"


@pytest.fixture(scope="module", autouse=True)
def _examples_cache(run_cache):
    """The examples plan as a user's scripts do: with the disk cache (the run's), so on compiled functions
    where a compiler exists, and the library's tasks they plan come from the library's builds."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SRL_CACHE", run_cache)
        yield


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(script, tmp_path, monkeypatch, capsys):
    if script.stem == STANDALONE:
        res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
        assert res.stdout.strip(), "an example prints what it found"
        assert "Traceback" not in res.stderr
        return
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", [str(script)])
    runpy.run_path(str(script), run_name="__main__")
    assert capsys.readouterr().out.strip(), "an example prints what it found"


def readme_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)


def test_readme_has_python_blocks():
    assert len(readme_blocks()) >= 3


@pytest.mark.parametrize("index", range(len(readme_blocks())))
def test_readme_block_runs(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = readme_blocks()[index]
    exec(compile(code, f"README.md block {index}", "exec"), {"__name__": "__readme__"})
