"""The planner's built problems: mapped transcription vs the first release, caches, design parameters, walls."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from srl_planner import Arm
from srl_planner.core.limits import Limit
from srl_planner.core.params import SrlParams
from srl_planner.model.dynamics import rnea_with_base_acceleration
from srl_planner.planning import DEFAULT_Q_REST, Phase, PhaseKind, Planner, PlanningProblem, cache, compiled

R, P, H = PhaseKind.REACH, PhaseKind.PRESS, PhaseKind.HOLD
KPS = 20.0
OLD = json.loads((Path(__file__).parent / "golden" / "planner_transcription_v1.json").read_text())["tasks"]
Q_REST_V1 = (-1.0, 1.7)  # [rad] the first release's rest posture (its end-effector 0.587 m forward: behind 0.6 m)
REACH = PlanningProblem((Phase(R, 1.0),), wall_forward_m=0.6, contact_up_m=0.1, friction=0.5, q_rest=Q_REST_V1)
PRESS_HOLD = PlanningProblem(
    (Phase(R, 1.0), Phase(P, 0.5, 23.0), Phase(H, 0.5, 23.0)), 0.6, 0.1, 0.5, panel_mass_kg=1.0, q_rest=Q_REST_V1
)


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """An empty disk cache, no solver built in this process, no C compiler: CasADi's serialised functions."""
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    monkeypatch.setenv("SRL_NO_COMPILE", "1")
    monkeypatch.setattr(cache, "MEMORY", {})
    return tmp_path


@pytest.mark.parametrize("name, problem", [("reach", REACH), ("press_hold", PRESS_HOLD)])
def test_mapped_transcription_matches_the_first_release(name, problem):
    """Same task, same grid: the stage-mapped NLP finds the first release's per-knot SX solution.

    The NLP now also keeps the links out of the wall over the whole motion; those rows are nearly
    active where the end-effector arrives at the wall, and IPOPT's barrier on them moves the joint
    angles by up to 6e-5 rad (1.1e-5 rad without the rows inside the intervals, under 1e-5 rad
    without any): hence 1e-4 rad on q, while the torques still agree to 1e-4 N·m.
    """
    out = Planner(Arm.default(), knots_per_second=KPS, solver="ipopt").solve(problem)
    assert out.feasible and out.verification.torque_error_Nm <= 1e-8
    old = OLD[name]
    np.testing.assert_allclose(out.trajectory.t, old["t"], atol=1e-12)
    np.testing.assert_allclose(out.trajectory.q, old["q"], atol=1e-4)
    np.testing.assert_allclose(out.trajectory.tau, old["tau"], atol=1e-4)


def test_disk_cache_hit_returns_the_fresh_solution(fresh):
    first = Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(REACH)
    assert first.feasible and list(fresh.glob("*.casadi.json"))
    cache.MEMORY.clear()
    again = Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(REACH)
    assert again.feasible and not again.stats.cached
    assert any(b.from_disk for b in cache.MEMORY.values())
    assert all(b.library is None for b in cache.MEMORY.values())  # no compiler: interpreted, nothing compiled
    np.testing.assert_allclose(again.trajectory.tau, first.trajectory.tau, atol=1e-12)
    np.testing.assert_allclose(again.trajectory.q, first.trajectory.q, atol=1e-12)


def test_corrupted_cache_file_is_rebuilt(fresh):
    first = Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(REACH)
    (path,) = fresh.glob("*.casadi.json")
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0x5A  # one flipped byte in the payload: the checksum no longer matches
    path.write_bytes(bytes(raw))
    cache.MEMORY.clear()
    again = Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(REACH)
    assert again.feasible
    assert not any(b.from_disk for b in cache.MEMORY.values())  # rebuilt, not trusted
    np.testing.assert_allclose(again.trajectory.tau, first.trajectory.tau, atol=1e-12)
    assert cache.load_built(path.name.split(".")[0]) is not None  # and stored again, intact


def test_truncated_or_foreign_cache_file_is_never_trusted(fresh):
    Planner(Arm.default(), knots_per_second=KPS, disk_cache=True).solve(REACH)
    (path,) = fresh.glob("*.casadi.json")
    key = path.name.split(".")[0]
    path.write_bytes(path.read_bytes()[:1000])
    assert cache.load_built(key) is None and not path.exists()
    path.write_text(json.dumps({"format": cache.FORMAT, "key": "another", "sha256": ""}) + "\n{}")
    assert cache.load_built(key) is None


@pytest.mark.parametrize("plugin, relaxed", [("fatrop", False), ("ipopt", True)])  # full Hessian; upper, with slacks
def test_per_knot_derivatives_equal_casadis_of_the_whole_graph(plugin, relaxed):
    """The oracle's gradient, Jacobian and Hessian (per-knot SX, scattered) against CasADi's expanded NLP's."""
    import casadi as ca

    from srl_planner.planning.oracle import build_oracle
    from srl_planner.planning.transcription import build_transcription

    planner = Planner(Arm.default(), knots_per_second=KPS, solver=plugin)
    config = planner.config_for(PRESS_HOLD, relaxed=relaxed)
    fns, lbg, ubg = build_oracle(config, planner.symbolic, plugin)
    tr = build_transcription(config, planner.symbolic)
    np.testing.assert_array_equal(lbg, tr.lbg)
    np.testing.assert_array_equal(ubg, tr.ubg)
    x, p = tr.nlp["x"], tr.nlp["p"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", tr.lbg.size)
    lag = lam_f * tr.nlp["f"] + ca.dot(lam_g, tr.nlp["g"])
    hess = ca.hessian(lag, x)[0]
    outs = [tr.nlp["f"], ca.gradient(tr.nlp["f"], x), ca.jacobian(tr.nlp["g"], x), hess, ca.gradient(lag, p)]
    ref = ca.Function("ref", [x, p, lam_f, lam_g], outs).expand()
    rng = np.random.default_rng(7)
    xv, lv = rng.normal(scale=0.3, size=x.shape[0]), rng.normal(size=lbg.size)
    pv = planner._task(PRESS_HOLD, config, np.array([-1.0, 1.7])).p
    f, grad, jac, hess_ref, grad_p = (np.array(ca.densify(v)) for v in ref(xv, pv, 0.7, lv))
    grad_out = fns["nlp_grad_f"](xv, pv)
    grad_f = grad_out[-1] if isinstance(grad_out, (tuple, list)) else grad_out
    hess_out = fns["nlp_hess_l"](xv, pv, 0.7, lv)
    hess_l = np.array(ca.densify(hess_out[-1] if isinstance(hess_out, (tuple, list)) else hess_out))
    if plugin == "ipopt":  # the upper triangle
        hess_ref = np.triu(hess_ref)
    np.testing.assert_allclose(float(fns["nlp_f"](xv, pv)), f.item(), rtol=1e-12)
    np.testing.assert_allclose(np.array(grad_f).ravel(), grad.ravel(), atol=1e-10)
    np.testing.assert_allclose(np.array(ca.densify(fns["nlp_jac_g"](xv, pv)[1])), jac, atol=1e-10)
    np.testing.assert_allclose(hess_l, hess_ref, atol=1e-9)
    np.testing.assert_allclose(np.array(fns["nlp_grad"](xv, pv, 0.7, lv)[3]).ravel(), grad_p.ravel(), atol=1e-9)
    # the compiled solver's torques: the same map, built without the NLP's rows
    from srl_planner.planning.transcription import torque_map

    np.testing.assert_array_equal(np.array(torque_map(config, planner.symbolic)(xv, pv)), np.array(tr.tau(xv, pv)))


def test_compiled_solver_finds_the_interpreted_solution_and_loads_from_disk(monkeypatch, tmp_path):
    """Compiled once into the cache, loaded again from it; a corrupted library is removed, never loaded."""
    if compiled.compiler() is None:
        pytest.skip("no C compiler: the interpreted path is the only one (tested above)")
    monkeypatch.setattr(cache, "MEMORY", {})
    interpreted = Planner(Arm.default(), knots_per_second=KPS, warm_start=False).solve(PRESS_HOLD)
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    cache.MEMORY.clear()
    first = Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(PRESS_HOLD)
    (built,) = cache.MEMORY.values()
    assert built.library is not None and built.library.exists() and not built.from_disk
    assert first.feasible and first.verification.torque_error_Nm <= 1e-8
    np.testing.assert_allclose(first.trajectory.q, interpreted.trajectory.q, atol=1e-9)
    np.testing.assert_allclose(first.trajectory.tau, interpreted.trajectory.tau, atol=1e-7)
    cache.MEMORY.clear()
    again = Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(PRESS_HOLD)
    (loaded,) = cache.MEMORY.values()
    assert loaded.from_disk and loaded.library == built.library and loaded.restored  # not set up again
    np.testing.assert_allclose(again.trajectory.tau, first.trajectory.tau, atol=1e-12)
    monkeypatch.setenv("SRL_CACHE", f"{tmp_path}/../{tmp_path.name}/")  # another spelling of the same folder
    cache.MEMORY.clear()
    Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(PRESS_HOLD)
    (spelled,) = cache.MEMORY.values()
    assert spelled.from_disk and spelled.restored and spelled.library == built.library  # its entry, as stored
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    # The cache folder moved: the stored set-up names the old library path, so the solver is set up again.
    moved = tmp_path / "moved"
    moved.mkdir()
    for path in tmp_path.glob("*.*"):
        (moved / path.name).write_bytes(path.read_bytes())
    monkeypatch.setenv("SRL_CACHE", str(moved))
    cache.MEMORY.clear()
    elsewhere = Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(PRESS_HOLD)
    (relocated,) = cache.MEMORY.values()
    assert relocated.from_disk and not relocated.restored and relocated.library.parent == moved
    np.testing.assert_allclose(elsewhere.trajectory.tau, first.trajectory.tau, atol=1e-12)
    cache.MEMORY.clear()  # its set-up was stored again, naming the new path: restored from now on
    Planner(Arm.default(), knots_per_second=KPS, disk_cache=True, warm_start=False).solve(PRESS_HOLD)
    (healed,) = cache.MEMORY.values()
    assert healed.from_disk and healed.restored and healed.library.parent == moved
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    raw = bytearray(built.library.read_bytes())
    raw[len(raw) // 2] ^= 0x5A
    built.library.unlink()  # a new file: this process still runs the library it loaded
    built.library.write_bytes(bytes(raw))
    key = built.library.name.split(".")[0]
    assert cache.load_built(key) is None  # checksum mismatch: never loaded
    assert not built.library.exists() and not (tmp_path / f"{key}.casadi.json").exists()


def test_a_changed_design_never_reuses_another_designs_constants(fresh):
    """Two designs share one built solver (same structure); each plan is its own design's, checked by Pinocchio."""
    base = SrlParams.default()
    longer = base.with_overrides({"arm.link1_length_m": 0.50, "arm.link1_mass_kg": 1.3, "arm.total_mass_kg": 2.9})
    arm_a, arm_b = Arm.from_params(base), Arm.from_params(longer)
    # The default (folded) rest posture: the first release's puts the longer arm's end-effector in the wall.
    reach = dataclasses.replace(REACH, q_rest=None)
    a = Planner(arm_a, knots_per_second=KPS, warm_start=False).solve(reach)
    b = Planner(arm_b, knots_per_second=KPS, warm_start=False).solve(reach)
    assert len(cache.MEMORY) == 1 and b.stats.cached  # one structure, one build
    assert a.feasible and b.feasible
    for arm, out in ((arm_a, a), (arm_b, b)):
        tr = out.trajectory
        ref = [rnea_with_base_acceleration(arm, tr.q[k], tr.v[k], tr.a[k], tr.force_on_env[k]) for k in range(len(tr))]
        np.testing.assert_allclose(tr.tau, ref, atol=1e-8)
        np.testing.assert_allclose(arm.forward_kinematics(tr.q[-1]), [0.6, 0.1], atol=1e-6)
    assert np.max(np.abs(a.trajectory.q - b.trajectory.q)) > 1e-2
    cache.MEMORY.clear()
    fresh_b = Planner(arm_b, knots_per_second=KPS, warm_start=False).solve(reach)
    np.testing.assert_allclose(fresh_b.trajectory.tau, b.trajectory.tau, atol=1e-6)


def test_plan_starting_in_contact_holds_the_reference_point():
    """The Crocoddyl reference hold: 1 s in contact at (0.430, 0.144) m pushing 23 N, from rest."""
    problem = PlanningProblem((Phase(H, 1.0, 23.0),), 0.430, 0.144, 0.5, initial_force_N=23.0)
    arm = Arm.default()
    out = Planner(arm, knots_per_second=100.0).solve(problem)
    assert out.feasible and out.verification.passed and len(out.trajectory) == 101
    tr = out.trajectory
    np.testing.assert_allclose([arm.forward_kinematics(q) for q in tr.q], np.tile([0.430, 0.144], (101, 1)), atol=1e-6)
    np.testing.assert_allclose(tr.v, 0.0, atol=1e-6)
    np.testing.assert_allclose(tr.force_on_env, np.tile([23.0, 0.0], (101, 1)), atol=1e-12)
    static = arm.static_torques(tr.q[0], [23.0, 0.0])
    np.testing.assert_allclose(tr.tau[50], static, atol=1e-6)


def test_only_in_range_posture_through_the_wall_is_infeasible_with_wall_collision():
    """Wall 0.15 m in front of the shoulder (0.27 m from the pelvis), contact 0.6 m above the shoulder.

    The elbow-up branch is outside the shoulder range; the elbow-down posture puts the elbow at
    0.39 m forward, 0.24 m past the wall plane (a hold that starts on the contact). From the folded
    rest the rest itself is in that wall already: its end-effector 0.282 m forward, at t = 0.
    """
    arm = Arm.default()
    (down, up) = arm.inverse_kinematics([0.15, 0.6])
    assert down.within_range and not up.within_range
    depth = arm.params.arm.link1_length_m * np.cos(down.q[0]) - 0.15
    problem = PlanningProblem((Phase(H, 0.5, 10.0),), 0.15, 0.6, 0.5, initial_force_N=10.0)
    out = Planner(arm, knots_per_second=KPS).solve(problem)
    assert not out.feasible
    (wall,) = [v for v in out.violations if v.limit is Limit.WALL_COLLISION]
    assert "link" in wall.where and wall.unit == "m" and wall.bound == 0.0
    assert wall.value == pytest.approx(depth, abs=1e-9) and wall.time_s == 0.0
    assert Limit.REACH not in {v.limit for v in out.violations}
    reach = PlanningProblem((Phase(R, 1.0), Phase(P, 0.5, 10.0), Phase(H, 0.5, 10.0)), 0.15, 0.6, 0.5)
    (rest,) = Planner(arm, knots_per_second=KPS).solve(reach).violations
    assert rest.where == "lower link at the end-effector" and rest.time_s == 0.0
    assert rest.value == pytest.approx(arm.forward_kinematics(DEFAULT_Q_REST)[0] - 0.15, abs=1e-12)


def test_large_force_inside_reach_is_not_a_reach_violation():
    """400 N at chest height: the point is inside the annulus, so the answer is torque, never "reach ... limit 0"."""
    problem = PlanningProblem((Phase(R, 1.0), Phase(P, 0.5, 400.0), Phase(H, 0.5, 400.0)), 0.43, 0.144, 0.5)
    out = Planner(Arm.default(), knots_per_second=KPS).solve(problem)
    assert not out.feasible
    limits = {v.limit for v in out.violations}
    assert Limit.REACH not in limits and Limit.JOINT_TORQUE in limits
    # Holding the contact posture takes far more than the bound: no primary solve, the relaxed one names it.
    assert out.stats.status == "not_solved_static_overload" and out.stats.relaxed_status is not None
    assert any("holding the contact posture" in n for n in out.notes)


def test_skipping_the_primary_solve_never_loses_a_feasible_plan(monkeypatch):
    """With the shortcut forced on (factor 0: every contact counts as overloaded), a feasible hold still
    comes out feasible and verified: the relaxed solve needs no slack and its solution is the plan."""
    from srl_planner.planning import screens

    monkeypatch.setattr(screens, "STATIC_OVERLOAD_FACTOR", 0.0)
    out = Planner(Arm.default(), knots_per_second=KPS).solve(PRESS_HOLD)
    notes = " ".join(out.notes)
    assert "holding the contact posture" in notes and "needed no relaxation" in notes
    assert out.feasible and out.verification.passed and not out.violations


def test_verbose_planner_prints_the_solver_log(capfd):
    out = Planner(Arm.default(), knots_per_second=KPS, verbose=True).solve(REACH)
    assert out.feasible
    log = capfd.readouterr().out
    assert "iter" in log and "objective" in log.lower()


def test_the_planner_reports_its_stages_to_its_log():
    stages: list[str] = []
    out = Planner(Arm.default(), knots_per_second=KPS, log=stages.append).solve(REACH)
    assert out.feasible
    assert "solving" in stages
    assert ("building" in stages) == (not out.stats.cached)  # a structure built earlier is reused, not rebuilt


def test_the_disk_cache_is_on_by_default_in_the_user_cache_folder(monkeypatch, tmp_path):
    monkeypatch.delenv("SRL_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache.enabled_by_default() and cache.cache_dir() == tmp_path / "srl_planner"
    monkeypatch.setenv("SRL_CACHE", "OFF")
    assert not cache.enabled_by_default()
    monkeypatch.setenv("SRL_CACHE", str(tmp_path / "mine"))
    assert cache.enabled_by_default() and cache.cache_dir() == tmp_path / "mine"


def test_checked_files_refuse_another_key_and_a_flipped_byte(tmp_path):
    from srl_planner.core.checked_file import read_payload, write_payload

    path = tmp_path / "sub" / "entry.json"
    write_payload(path, "fmt-1", "k", b'{"a": 1}')
    assert read_payload(path, "fmt-1", "k") == b'{"a": 1}'
    assert read_payload(tmp_path / "missing.json", "fmt-1", "k") is None
    for fmt, key in (("fmt-2", "k"), ("fmt-1", "other")):
        with pytest.raises(ValueError, match="stale header"):
            read_payload(path, fmt, key)
    raw = bytearray(path.read_bytes())
    raw[-2] ^= 0x01
    path.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="checksum"):
        read_payload(path, "fmt-1", "k")
    assert [p.name for p in path.parent.iterdir()] == ["entry.json"]  # no temporary file left behind


def test_a_hold_that_starts_on_the_wall_point_while_the_mount_sways_verifies():
    """On the wall point at t = 0 the joints move with the sway (J v = -m'): only the end-effector's world
    velocity is zero there, so the check of the start at rest does not apply."""
    from srl_planner.planning import MountMotion

    problem = PlanningProblem(
        (Phase(H, 1.0, 20.0),), 0.55, 0.1, 0.5, initial_force_N=20.0, mount_motion=MountMotion(0.02, 0.0, 1.0)
    )
    out = Planner(Arm.default(), knots_per_second=30.0).solve(problem)
    assert out.feasible and out.verification.passed
    assert np.max(np.abs(out.trajectory.v[0])) > 0.1  # the joints do move at the start


def test_the_workspace_screen_reads_only_the_pinned_knots():
    """A stroke's sliding knots hold the forward coordinate only (their stored height is the stroke's start):
    the annulus test, the reach slack and the workspace screen read the knots pinned in both coordinates."""
    from srl_planner.planning import MountMotion
    from srl_planner.planning.config import knot_values
    from srl_planner.planning.diagnostics import outside_annulus

    arm = Arm.default()
    phases = (Phase(R, 0.7), Phase(P, 0.3, 5.0), Phase(PhaseKind.STROKE, 1.0, 5.0, to_up_m=0.0))
    problem = PlanningProblem(phases, 0.6, 0.4, 0.5, mount_motion=MountMotion(0.0, 0.1, 0.5))
    planner = Planner(arm, knots_per_second=KPS)
    knots = knot_values(planner.config_for(problem), problem, 9.81)
    rows, _, _ = outside_annulus(arm, knots)
    sliding = knots.contact_mask.any(axis=1) & ~knots.contact_mask.all(axis=1)
    assert sliding.any() and not sliding[rows].any() and knots.contact_mask[rows].all()


def _lean_and_full(planner: Planner, problem: PlanningProblem):
    full = planner.config_for(problem)
    lean = full.primary()
    assert lean != full and not lean.every_interval_wall_rows and full.every_interval_wall_rows
    return lean, full


def test_the_interval_rows_left_out_are_checked_as_the_full_structure_writes_them(arm):
    """``interval_wall_depth`` on a random motion equals the deepest of the full structure's own rows there.

    The primary structure keeps the rows inside the free intervals next to contact only; the check
    evaluates the others. Reference: the full structure's stage functions (CasADi, the same rows the
    solver would carry) at every interval the primary structure leaves out.
    """
    from srl_planner.model.symbolic import SymbolicArm
    from srl_planner.planning import MountMotion
    from srl_planner.planning.layout import KNOT, STAGE, STATE_SIZE
    from srl_planner.planning.transcription import (
        SUBKNOT_FRACTIONS,
        interval_wall_depth,
        stage_function,
        stage_keys,
    )  # fmt: skip

    planner = Planner(arm, knots_per_second=KPS)
    # A nearer wall (some random points go past it), the mount swaying, and free intervals of three
    # lengths before and after the contact (0.93 s / 19, 0.5 s / 10, 0.67 s / 13 knots).
    phases = (Phase(R, 0.93), Phase(P, 0.5, 23.0), Phase(H, 0.5, 23.0), Phase(PhaseKind.RELEASE, 0.67))
    problem = PlanningProblem(phases, 0.5, 0.1, 0.5, q_rest=Q_REST_V1, mount_motion=MountMotion(0.02, 0.01, 1.3))
    lean, full = _lean_and_full(planner, problem)
    task = planner._task(problem, full, np.array(Q_REST_V1))
    rng = np.random.default_rng(7)
    n = full.n_intervals
    nz = STAGE.size
    posture = np.tile(np.r_[-0.6, 1.2, np.zeros(nz - 2)], n + 1)[: nz * n + STATE_SIZE]  # q about (-0.6, 1.2)
    x = posture + rng.normal(scale=0.6, size=posture.size)
    sym = SymbolicArm(arm)
    G = task.p[: task.p.size - KNOT.size * (n + 1)]
    PK = task.p[G.size :].reshape(n + 1, KNOT.size)
    checked = full.free_intervals() & ~lean.wall_rows_between_knots()
    assert checked.sum() > 10 and (full.free_intervals() & ~checked).sum() >= 2  # those next to contact
    at = np.flatnonzero(checked)  # the knots that begin those intervals (the knot values are per knot)
    assert np.ptp(task.knots.h[at]) > 1e-3 and np.ptp(task.knots.mount[at, 0]) > 1e-3
    inside = len(SUBKNOT_FRACTIONS) * 2  # elbow and end-effector at each fraction
    keys, lean_keys = stage_keys(full), stage_keys(lean)
    reference = np.full(n, -np.inf)
    for k in np.flatnonzero(checked):
        assert keys[k].walls_inside and not lean_keys[k].walls_inside
        args = (x[nz * k : nz * (k + 1)], x[nz * (k + 1) : nz * (k + 1) + STATE_SIZE], PK[k], G)
        rows, rows_lean = (
            np.array(stage_function(c, sym, key)[0](*args)).ravel()
            for c, key in ((full, keys[k]), (lean, lean_keys[k]))
        )
        # The full stage is the lean one with the interval's rows inserted: find them, check the rest is equal.
        i = next((i for i, (a, b) in enumerate(zip(rows, rows_lean, strict=False)) if a != b), rows_lean.size)
        assert rows.size == rows_lean.size + inside
        np.testing.assert_array_equal(np.r_[rows[:i], rows[i + inside :]], rows_lean)
        reference[k] = rows[i : i + inside].max()
    depth, where = interval_wall_depth(lean, sym, x, task.knots, problem.wall_forward_m)
    assert depth > 0.0  # the random motion crosses the wall inside some interval
    assert depth == pytest.approx(reference.max(), abs=1e-12) and where == int(np.argmax(reference))


def test_the_primary_solve_stands_only_where_the_rows_it_left_out_hold(arm, monkeypatch):
    """The lean structure's plan when its left-out rows hold; otherwise the full structure solves from it.

    Forcing the check to fail (tolerance -1 m) runs the full structure from the lean solution: it lands
    on the full structure's own plan (solved from the guess with the lean step switched off).
    """
    from srl_planner.planning import planner as planner_module
    from srl_planner.planning.config import TranscriptionConfig
    from srl_planner.planning.solve import SolverName

    monkeypatch.setattr(cache, "MEMORY", {})
    planner = Planner(arm, knots_per_second=KPS, warm_start=False)
    lean, full = _lean_and_full(planner, PRESS_HOLD)
    keys = {c: planner._key(c, SolverName.FATROP) for c in (lean, full)}
    out = planner.solve(PRESS_HOLD)
    assert out.feasible and out.verification.passed and out.stats.solver == "fatrop"
    assert set(cache.MEMORY) == {keys[lean]}  # the full structure was never built
    monkeypatch.setattr(planner_module, "INTERVAL_WALL_TOLERANCE_M", -1.0)
    forced = Planner(arm, knots_per_second=KPS, warm_start=False).solve(PRESS_HOLD)
    assert set(cache.MEMORY) == {keys[lean], keys[full]}
    assert forced.feasible and forced.verification.passed
    monkeypatch.setattr(TranscriptionConfig, "primary", lambda self: self)
    reference = Planner(arm, knots_per_second=KPS, warm_start=False).solve(PRESS_HOLD)
    np.testing.assert_allclose(forced.trajectory.q, reference.trajectory.q, atol=1e-6)
    np.testing.assert_allclose(out.trajectory.tau, reference.trajectory.tau, atol=1e-4)


def test_ipopt_solves_the_task_structure_itself(arm, monkeypatch):
    """The fallback solver carries every interval row: only the task's own structure is built for it."""
    from srl_planner.planning.solve import SolverName

    monkeypatch.setattr(cache, "MEMORY", {})
    planner = Planner(arm, knots_per_second=KPS, solver="ipopt", warm_start=False)
    full = planner.config_for(PRESS_HOLD)
    assert planner.structure_key(PRESS_HOLD) == full != full.primary()
    out = planner.solve(PRESS_HOLD)
    assert out.feasible and out.verification.passed and out.stats.solver == "ipopt"
    assert set(cache.MEMORY) == {planner._key(full, SolverName.IPOPT)}
    fatrop = Planner(arm, knots_per_second=KPS)  # fatrop's key is its first structure until fatrop fails there
    assert fatrop.structure_key(PRESS_HOLD) == full.primary()
    fatrop._remember_fatrop_failed(full)
    assert fatrop.structure_key(PRESS_HOLD) == full
