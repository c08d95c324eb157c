"""Compiled stages (srl_planner.planning.stage_library): compiled once per stage key, shared by every horizon."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from srl_planner import Arm
from srl_planner.planning import Phase, PhaseKind, Planner, PlanningProblem, cache, compiled
from srl_planner.planning.oracle import build_oracle
from srl_planner.planning.stage_library import compiled_stages, stage_hash
from srl_planner.planning.transcription import stage_keys

R, P, H = PhaseKind.REACH, PhaseKind.PRESS, PhaseKind.HOLD
KPS = 20.0
Q_REST = (-1.0, 1.7)  # [rad] end-effector 0.587 m forward, behind the 0.6 m wall


def _press_hold(hold_s: float) -> PlanningProblem:
    phases = (Phase(R, 1.0), Phase(P, 0.5, 23.0), Phase(H, hold_s, 23.0))
    return PlanningProblem(phases, 0.6, 0.1, 0.5, panel_mass_kg=1.0, q_rest=Q_REST)


pytestmark = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler: nothing is compiled")


@pytest.fixture(scope="module")
def compiled_once(tmp_path_factory):
    """A cache folder holding the plain press-hold's stages, compiled once for this module."""
    folder = tmp_path_factory.mktemp("stages")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SRL_CACHE", str(folder))
        planner = Planner(Arm.default(), knots_per_second=KPS)
        compiled_stages(planner.structure_key(_press_hold(0.5)), planner.symbolic, triu=False)
    return folder


@pytest.fixture
def folder(monkeypatch, tmp_path, compiled_once):
    """A copy of :func:`compiled_once`'s folder as this test's cache folder."""
    for path in compiled_once.iterdir():
        (tmp_path / path.name).write_bytes(path.read_bytes())
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    monkeypatch.setattr(cache, "MEMORY", {})
    return tmp_path


def _stage_files(folder) -> dict[str, tuple]:
    """Each stage file's contents and its object's write time (a load marks only the metadata used)."""
    out = {}
    for p in folder.iterdir():
        if p.name.endswith((".o", ".stage.json")):
            out[p.name] = (p.read_bytes(), p.stat().st_mtime_ns if p.suffix == ".o" else None)
    return out


def test_another_horizon_compiles_no_stage_again_and_plans_as_interpreted(folder, monkeypatch):
    """A longer hold (same stage keys, another horizon) links the stored stages; plans equal the interpreted ones."""
    arm = Arm.default()
    stored = _stage_files(folder)
    assert len([n for n in stored if n.endswith(".o")]) == len(set(stage_keys(first_config(arm))))
    first = Planner(arm, knots_per_second=KPS, disk_cache=True, warm_start=False).solve(_press_hold(0.5))
    assert first.feasible and first.verification.passed and _stage_files(folder) == stored
    longer = _press_hold(0.8)
    config = Planner(arm, knots_per_second=KPS).structure_key(longer)
    stages = compiled_stages(config, Planner(arm, knots_per_second=KPS).symbolic, triu=False)
    assert not any(s.compiled_now for s in stages.values())
    cache.MEMORY.clear()
    again = Planner(arm, knots_per_second=KPS, disk_cache=True, warm_start=False).solve(longer)
    assert _stage_files(folder) == stored  # not one stage compiled or written again
    monkeypatch.setenv("SRL_NO_COMPILE", "1")  # the same task on CasADi's interpreted functions
    cache.MEMORY.clear()
    interpreted = Planner(arm, knots_per_second=KPS, disk_cache=False, warm_start=False).solve(longer)
    assert again.feasible and interpreted.feasible and again.verification.torque_error_Nm <= 1e-8
    np.testing.assert_allclose(again.trajectory.q, interpreted.trajectory.q, atol=1e-9)
    np.testing.assert_allclose(again.trajectory.tau, interpreted.trajectory.tau, atol=1e-7)


def first_config(arm):
    return Planner(arm, knots_per_second=KPS).structure_key(_press_hold(0.5))


@pytest.mark.parametrize(
    "plugin, relaxed, primary", [("fatrop", False, True), ("fatrop", False, False), ("ipopt", True, False)]
)
def test_the_assembly_on_compiled_stages_equals_the_one_on_symbolic_stages(folder, plugin, relaxed, primary):
    """Every nlp_* output, on the stages' externals against the per-knot SX functions, at a random point.

    ``primary``: fatrop's first structure (:meth:`~.config.TranscriptionConfig.primary`), else the task's.
    """
    planner = Planner(Arm.default(), knots_per_second=KPS, solver=plugin)
    config = planner.config_for(_press_hold(0.5), relaxed=relaxed)
    config = config.primary() if primary else config
    stages = compiled_stages(config, planner.symbolic, triu=plugin == "ipopt")
    on_stages, lbg, ubg = build_oracle(config, planner.symbolic, plugin, stages=lambda k: stages[k].local)
    symbolic, lbg_sx, ubg_sx = build_oracle(config, planner.symbolic, plugin)
    np.testing.assert_array_equal(lbg, lbg_sx)
    np.testing.assert_array_equal(ubg, ubg_sx)
    rng = np.random.default_rng(3)
    x = rng.normal(scale=0.3, size=symbolic["nlp"].size1_in(0))
    p = planner._task(_press_hold(0.5), config, np.array(Q_REST)).p
    lam = rng.normal(size=lbg.size)
    for name, args in (
        ("nlp_f", (x, p)), ("nlp_g", (x, p)), ("nlp_grad_f", (x, p)), ("nlp_jac_g", (x, p)),
        ("nlp_hess_l", (x, p, 0.7, lam)), ("nlp_grad", (x, p, 0.7, lam)),
    ):  # fmt: skip
        got, want = on_stages[name].call(list(args)), symbolic[name].call(list(args))
        assert len(got) == len(want)
        for a, b in zip(got, want, strict=True):
            assert a.sparsity() == b.sparsity(), name
            np.testing.assert_allclose(np.array(ca.densify(a)), np.array(ca.densify(b)), rtol=1e-12, atol=1e-12)


def test_a_damaged_stage_is_compiled_again_never_linked(folder):
    planner = Planner(Arm.default(), knots_per_second=KPS)
    config = planner.structure_key(_press_hold(0.5))
    key = stage_keys(config)[1]
    h = stage_hash(config, key, triu=False)
    obj = folder / f"{h}.o"
    raw = bytearray(obj.read_bytes())
    raw[len(raw) // 2] ^= 0x5A
    obj.write_bytes(bytes(raw))
    (folder / f"{stage_hash(config, stage_keys(config)[-1], triu=False)}.stage.json").write_text("{}\n")  # no header
    again = compiled_stages(config, planner.symbolic, triu=False)
    redone = {k for k, s in again.items() if s.compiled_now}
    assert redone == {key, stage_keys(config)[-1]}
    assert obj.read_bytes() != bytes(raw)  # compiled again, not the damaged file
    assert not any(s.compiled_now for s in compiled_stages(config, planner.symbolic, triu=False).values())


def test_the_hash_separates_what_the_code_depends_on():
    planner = Planner(Arm.default(), knots_per_second=KPS)
    config = planner.config_for(_press_hold(0.5))
    key = stage_keys(config)[0]
    hashes = {
        stage_hash(config, key, False),
        stage_hash(config, key, True),  # IPOPT's upper triangle
        stage_hash(config.with_relaxed(True), key, False),
        stage_hash(config, stage_keys(config)[-1], False),
    }
    assert len(hashes) == 4
    assert stage_hash(planner.config_for(_press_hold(0.9)), key, False) == stage_hash(config, key, False)


def test_a_broken_compiler_leaves_the_interpreted_solver_and_no_stage(folder, monkeypatch, tmp_path_factory):
    """``$CC`` answers ``--version`` but compiles nothing: the plan runs on interpreted functions, nothing is stored."""
    fake = tmp_path_factory.mktemp("cc") / "broken-cc"
    fake.write_text(
        '#!/bin/sh\n[ "$1" = "--version" ] && { echo "broken-cc 1.0"; exit 0; }\necho "error: no" >&2\nexit 1\n'
    )
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    before = set(folder.iterdir())
    out = Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(_press_hold(0.5))
    (built,) = cache.MEMORY.values()
    assert out.feasible and out.verification.passed and built.library is None
    new = set(folder.iterdir()) - before  # nor the interpreted stand-in under the compiled key: the next one compiles
    assert not [p for p in new if p.suffix in (".o", ".so", ".json") or p.name.startswith(".build-")], new


def test_the_structure_links_the_stages_it_loaded_even_if_their_files_go(folder, monkeypatch):
    """Another process may trim the stage files between their load and the link: the link uses the checked bytes."""
    from srl_planner.planning import builder

    loaded = builder.compiled_stages

    def then_trimmed(*args, **kwargs):
        stages = loaded(*args, **kwargs)
        for path in folder.iterdir():
            if path.suffix == ".o" or path.name.endswith(".stage.json"):
                path.unlink()
        return stages

    monkeypatch.setattr(builder, "compiled_stages", then_trimmed)
    out = Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(_press_hold(0.5))
    (built,) = cache.MEMORY.values()
    assert out.feasible and built.library is not None and built.library.exists()  # compiled, not the stand-in


def test_processes_sharing_a_folder_compile_each_stage_once(tmp_path):
    """Two processes building one structure at once on an empty folder: each stage is compiled by one of them."""
    import os
    import subprocess
    import sys

    log = tmp_path / "cc.log"
    wrapper = tmp_path / "logging-cc"
    wrapper.write_text(f'#!/bin/sh\necho "$@" >> {log}\nexec gcc "$@"\n')
    wrapper.chmod(0o755)
    code = (
        "from srl_planner import Arm\n"
        "from srl_planner.planning import Phase, PhaseKind, Planner, PlanningProblem\n"
        "p = PlanningProblem((Phase(PhaseKind.REACH, 0.5),), 0.6, 0.1, 0.5, q_rest=(-1.0, 1.7))\n"
        "planner = Planner(Arm.default(), knots_per_second=10.0, disk_cache=True)\n"
        "assert planner.solve(p).feasible\n"
    )
    env = {**os.environ, "SRL_CACHE": str(tmp_path / "cache"), "CC": str(wrapper)}
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env) for _ in range(2)]
    assert [proc.wait(timeout=300) for proc in procs] == [0, 0]
    compiles = [line for line in log.read_text().splitlines() if " -c " in f" {line} "]
    outputs = [(line, line.split(" -o ")[1].split()[0].rsplit("/", 1)[1]) for line in compiles]
    stage_compiles = [line for line, out in outputs if out.startswith("stage_")]  # not the assembly's files
    objects = [out for _, out in outputs if out.startswith("stage_")]
    assert objects and len(objects) == len(set(objects)), stage_compiles  # none twice
    assert len(list((tmp_path / "cache").glob("*.o"))) == len(objects)


def test_a_turn_nests_and_never_waits_forever_for_a_stopped_process(tmp_path, monkeypatch):
    import os
    import signal
    import subprocess
    import sys
    import time

    from srl_planner.planning import stage_library

    with stage_library._turn(tmp_path), stage_library._turn(tmp_path):  # the same process again: no wait
        pass
    holder = subprocess.Popen(
        [sys.executable, "-c", (
            "import fcntl, os, sys, time\n"
            f"fd = os.open({str(tmp_path / '.stages.lock')!r}, os.O_RDONLY | os.O_CREAT, 0o666)\n"
            "fcntl.flock(fd, fcntl.LOCK_EX)\nprint('held', flush=True)\ntime.sleep(60)\n"
        )],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        os.kill(holder.pid, signal.SIGSTOP)  # holds the turn and never lets go
        monkeypatch.setattr(stage_library, "TURN_WAIT_S", 0.5)
        t0 = time.monotonic()
        with stage_library._turn(tmp_path):
            waited = time.monotonic() - t0
        assert 0.5 <= waited < 5.0
    finally:
        holder.kill()
        holder.wait()
