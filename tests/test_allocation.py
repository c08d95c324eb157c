"""Allocation of joint torques to the four clutches: hand example, limits, optimality, batch, bad input."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog, minimize

from srl_planner.actuation import allocation as alloc
from srl_planner.actuation.allocation import (
    Allocator,
    Backend,
    Method,
    allocate_batch,
    closed_form_forces,
    coupled_forces,
    rate_limit_fraction,
)
from srl_planner.actuation.hydraulics import CYLINDERS, HydraulicChain
from srl_planner.core.errors import InputError, ParameterError
from srl_planner.core.limits import Limit, Violation
from srl_planner.core.params import SrlParams
from srl_planner.report.actuation_plots import plot_allocation

PARAMS = SrlParams.default()
TOL_N = 1e-9  # feasibility slack allowed on forces [N] (round-off on ~1e3 N)
LP_TOL_N = 1e-6  # HiGHS solutions may break bounds by its primal feasibility tolerance (1e-7 scaled) [N]


# -- independent reference (scipy) ----------------------------------------------------------
def constraints_of(chain: HydraulicChain, lo, hi, sum_min):
    """Inequalities A F <= b of one tick, written from the raw chain values."""
    A = [np.ones(4)]
    b = [chain.motor_torque_max_Nm / (chain.master_area_m2 * chain.clutch_pulley_radius_m / chain.slave_area_m2)]
    A += [-np.array([1.0, 1.0, 0, 0]), -np.array([0, 0, 1.0, 1.0])]
    b += [-sum_min, -sum_min]
    return np.array(A), np.array(b), list(zip(lo, hi, strict=True))


def reference_reachable(chain, tau, lo, hi, sum_min):
    """HiGHS LP: least total force with the torque equality; None when infeasible (unreachable)."""
    A, b, bounds = constraints_of(chain, lo, hi, sum_min)
    res = linprog(np.ones(4), A_ub=A, b_ub=b, A_eq=chain.B, b_eq=tau, bounds=bounds, method="highs")
    return res.x if res.status == 0 else None


def reference_least_error(chain, tau, lo, hi, sum_min, start):
    """SLSQP: least squared torque error subject to every constraint."""
    A, b, bounds = constraints_of(chain, lo, hi, sum_min)
    B = chain.B
    res = minimize(
        lambda F: float(np.sum((B @ F - tau) ** 2)),
        start,
        jac=lambda F: 2.0 * B.T @ (B @ F - tau),
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": lambda F: b - A @ F, "jac": lambda F: -A}],
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 500},
    )
    return res.x


# -- hand-computed example ------------------------------------------------------------------
def test_hand_example_39_Nm_at_the_shoulder():
    """39 N·m at the shoulder, worked by hand.

    r1 = 44 mm / 115° = 21.92 mm -> net force 39 / 0.02192 = 1779.0 N. The antagonist
    (shoulder-) sits at preload 50 kPa x 671 mm² = 33.55 N, so the driving
    cylinder carries 1779.0 + 33.55 = 1812.6 N = 2.701 MPa. Without preload it
    is the DESIGN §4 figure: 1779 N = 2.651 MPa. Master force = p x 826 mm²,
    clutch torque = master force x 6 mm, current = 3.5 A x T / 14 N·m.
    """
    r1 = 0.044 / math.radians(115.0)
    net = 39.0 / r1
    preload = 50e3 * 671e-6
    result = Allocator(PARAMS, rate_limit=False).allocate(np.array([39.0, 0.0]))
    assert net == pytest.approx(1779.0, abs=0.5)
    assert result.force_N[0] == pytest.approx(net + preload, rel=1e-12)
    assert result.force_N[0] == pytest.approx(1812.6, abs=0.05)
    assert result.pressure_Pa[0] == pytest.approx(2.701e6, rel=1e-3)
    np.testing.assert_allclose(result.force_N[1:], preload, rtol=1e-12)  # opposite + elbow at preload
    np.testing.assert_allclose(result.pressure_Pa[1:], 50e3, rtol=1e-12)
    master = result.pressure_Pa[0] * 826e-6
    assert result.master_force_N[0] == pytest.approx(master, rel=1e-12)
    assert result.clutch_torque_Nm[0] == pytest.approx(master * 0.006, rel=1e-12)
    assert result.current_A[0] == pytest.approx(3.5 * master * 0.006 / 14.0, rel=1e-12)
    assert abs(result.error_Nm).max() <= 1e-9
    assert result.reached == (True, True) and result.binding == (None, None)
    # no preload: the paper-derived 1.78 kN and 2.65 MPa
    bare = Allocator(PARAMS, preload_Pa=0.0, rate_limit=False).allocate(np.array([39.0, 0.0]))
    assert bare.force_N[0] == pytest.approx(1780.0, rel=0.005)
    assert bare.pressure_Pa[0] == pytest.approx(2.65e6, rel=0.005)
    assert bare.force_N[1] == 0.0
    # negative torque: the roles swap
    neg = Allocator(PARAMS, rate_limit=False).allocate(np.array([-39.0, 0.0]))
    assert neg.force_N[1] == pytest.approx(net + preload) and neg.force_N[0] == pytest.approx(preload)


def test_cocontraction_holds_both_cylinders_then_fades():
    cc = 200e3
    allocator = Allocator(PARAMS, cocontraction_Pa=cc, rate_limit=False)
    rest = allocator.allocate(np.zeros(2))
    np.testing.assert_allclose(rest.pressure_Pa, 50e3 + cc, rtol=1e-12)
    r1 = PARAMS.joint_pulley_radius_m[0]
    small = allocator.allocate(np.array([1.0, 0.0]))  # net 45.6 N < 2 x 134 N of co-contraction
    assert small.force_N[0] + small.force_N[1] == pytest.approx(2 * (50e3 + cc) * 671e-6)
    assert small.tau_Nm[0] == pytest.approx(1.0, abs=1e-9)
    large = allocator.allocate(np.array([30.0, 0.0]))
    assert large.force_N[1] == pytest.approx(50e3 * 671e-6)  # faded: antagonist back at preload
    assert large.force_N[0] == pytest.approx(30.0 / r1 + 50e3 * 671e-6)


def test_rate_limit_fraction_and_step():
    alpha = rate_limit_fraction(1 / 1500, 0.010)
    assert alpha == pytest.approx(1 - math.exp(-1 / 15))
    allocator = Allocator(PARAMS)
    chain = allocator.chain
    assert allocator.max_force_step_N == pytest.approx((chain.force_max_N - chain.force_min_N) * alpha)
    assert 110.0 < allocator.max_force_step_N < 130.0
    # a step demand from rest: the driving force follows the lag's exact step response
    allocator.reset(np.full(4, chain.force_min_N))
    forces = [allocator.allocate(np.array([39.0, 0.0])).force_N[0] for _ in range(200)]
    k = np.arange(1, 201)
    lag = chain.force_max_N - (chain.force_max_N - chain.force_min_N) * (1 - alpha) ** k
    target = 39.0 / chain.joint_pulley_radius_m[0] + chain.force_min_N
    np.testing.assert_allclose(forces, np.minimum(lag, target), rtol=1e-12)
    assert forces[-1] == pytest.approx(target)


# -- property tests -------------------------------------------------------------------------
@st.composite
def designs(draw):
    overrides = {
        "hydraulics.clutch_torque_max_Nm": draw(st.floats(3.0, 40.0)),
        "hydraulics.motor_torque_max_Nm": draw(st.floats(8.0, 60.0)),
        "hydraulics.min_pressure_Pa": draw(st.one_of(st.just(0.0), st.floats(1e3, 300e3))),
        "hydraulics.slave_area_m2": draw(st.floats(300e-6, 1200e-6)),
        "hydraulics.master_area_m2": draw(st.floats(300e-6, 1200e-6)),
        "hydraulics.clutch_pulley_radius_m": draw(st.floats(0.003, 0.012)),
        "hydraulics.pressure_rating_Pa": draw(st.floats(1.5e6, 5e6)),
    }
    return PARAMS.with_overrides(overrides)


@st.composite
def ticks(draw):
    """A design, a co-contraction, a previous state (or none) and a demand."""
    params = draw(designs())
    try:
        chain = HydraulicChain.from_params(params)
        problem = alloc.AllocationProblem(params, None, 0.0)
    except ParameterError:
        params = PARAMS
        chain = HydraulicChain.from_params(params)
        problem = alloc.AllocationProblem(params, None, 0.0)
    cap = chain.capacity_Nm()
    cc_max = max(0.0, min(problem.f_max - problem.f_min, problem.f_budget / 4 - problem.f_min)) / chain.slave_area_m2
    cc = draw(st.sampled_from([0.0, 0.0, 0.3])) * cc_max
    tau = np.array([draw(st.floats(-1.6, 1.6)) * cap[0], draw(st.floats(-1.6, 1.6)) * cap[1]])
    previous = None
    if draw(st.booleans()):
        # a previous allocation of some earlier demand, so it satisfies every constraint
        earlier = np.array([draw(st.floats(-1.2, 1.2)) * cap[0], draw(st.floats(-1.2, 1.2)) * cap[1]])
        previous = Allocator(params, cocontraction_Pa=cc, rate_limit=False).allocate(earlier).force_N
        if draw(st.booleans()):  # a demand near the earlier one: reachable within one tick's lag
            tau = earlier + np.array([draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0))])
    return params, cc, previous, tau


def _run(params, cc, previous, tau, backend=Backend.EXACT):
    allocator = Allocator(params, cocontraction_Pa=cc, backend=backend)
    if previous is not None:
        allocator.reset(previous)
    problem = allocator._problem
    lo, hi = problem.rate_box(previous, allocator.alpha)
    return allocator, allocator.allocate(tau), lo, hi, problem


@settings(max_examples=2500, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(ticks())
def test_property_never_exceeds_a_limit(case):
    params, cc, previous, tau = case
    allocator, result, lo, hi, problem = _run(params, cc, previous, tau)
    h = params.hydraulics
    F = result.force_N
    # limits recomputed from the raw parameters
    assert np.all(result.pressure_Pa <= h.pressure_rating_Pa * (1 + 1e-12))
    assert np.all(result.clutch_torque_Nm <= h.clutch_torque_max_Nm * (1 + 1e-12))
    assert result.motor_torque_Nm <= h.motor_torque_max_Nm * (1 + 1e-12)
    assert np.all(result.pressure_Pa >= h.min_pressure_Pa * (1 - 1e-12))
    assert np.all(F[0:2].sum() >= 2 * (h.min_pressure_Pa + cc) * h.slave_area_m2 - TOL_N)
    assert np.all(F[2:4].sum() >= 2 * (h.min_pressure_Pa + cc) * h.slave_area_m2 - TOL_N)
    if previous is not None:
        alpha = 1 - math.exp(-allocator.dt_s / params.line.clutch_time_constant_s)
        step = np.abs(F - previous)
        assert np.all(step <= allocator.max_force_step_N + TOL_N)
        assert np.all(F <= previous + alpha * (problem.f_max - previous) + TOL_N)
        assert np.all(F >= previous - alpha * (previous - problem.f_min) - TOL_N)
    np.testing.assert_allclose(result.tau_Nm, allocator.chain.B @ F)


@settings(max_examples=400, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(ticks())
def test_property_exact_when_reachable_least_error_otherwise(case):
    params, cc, previous, tau = case
    allocator, result, lo, hi, problem = _run(params, cc, previous, tau)
    chain = allocator.chain
    S = problem.sum_min[0]
    lp = reference_reachable(chain, tau, lo, hi, S)
    if lp is not None:
        # reachable: exact torque and the least total clutch torque
        assert np.abs(result.error_Nm).max() <= 1e-6
        assert result.reached == (True, True) and result.binding == (None, None)
        assert result.force_N.sum() <= lp.sum() * (1 + 1e-9) + LP_TOL_N
    else:
        ref = reference_least_error(chain, tau, lo, hi, S, result.force_N)
        ref_err = np.sum((chain.B @ ref - tau) ** 2)
        err = np.sum(result.error_Nm**2)
        assert err <= ref_err * (1 + 1e-7) + 1e-10
        assert not all(result.reached)
        # binding limit, decided independently from the relaxed problem
        relaxed = closed_form_forces(tau, problem.radius, lo, hi, problem.sum_min)
        budget_binds = relaxed.sum() > problem.f_budget
        h = params.hydraulics
        rating = h.pressure_rating_Pa * h.slave_area_m2
        clutch = h.clutch_torque_max_Nm / (h.clutch_pulley_radius_m * h.master_area_m2) * h.slave_area_m2
        static = Limit.LINE_PRESSURE if rating <= clutch else Limit.CLUTCH_TORQUE
        preload_N = h.min_pressure_Pa * h.slave_area_m2
        for j in range(2):
            net = abs(tau[j]) / params.joint_pulley_radius_m[j]
            needs = max(preload_N + net, (problem.sum_min[j] + net) / 2)  # driving cylinder, no upper limits
            if result.reached[j]:
                assert result.binding[j] is None
            elif needs > min(rating, clutch):
                assert result.binding[j] is static
            elif budget_binds:
                assert result.binding[j] is Limit.MOTOR_TORQUE
            elif previous is None:
                pytest.fail(f"joint {j} short of its demand with no limit at its bound")
            else:
                # rate-limited start: either a static limit binds or only the clutch lag does
                assert result.binding[j] in (None, chain.force_limit)
                if result.binding[j] is None:
                    assert any(result.rate_limited[2 * j : 2 * j + 2])


@settings(max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(ticks())
def test_property_active_set_matches_scipy_when_the_budget_binds(case):
    params, cc, previous, tau = case
    problem = alloc.AllocationProblem(params, None, cc)
    alpha = rate_limit_fraction(1 / 1500, params.line.clutch_time_constant_s)
    lo, hi = problem.rate_box(previous, alpha)
    F = coupled_forces(tau, problem.radius, lo, hi, problem.sum_min, problem.f_budget)
    chain = problem.chain
    assert F.sum() <= problem.f_budget * (1 + 1e-12)
    assert np.all(F >= lo - TOL_N) and np.all(F <= hi + TOL_N)
    ref = reference_least_error(chain, tau, lo, hi, problem.sum_min[0], F)
    assert np.sum((chain.B @ F - tau) ** 2) <= np.sum((chain.B @ ref - tau) ** 2) * (1 + 1e-7) + 1e-10
    lp = reference_reachable(chain, tau, lo, hi, problem.sum_min[0])
    if lp is not None:
        np.testing.assert_allclose(chain.B @ F, tau, atol=1e-6)
        assert F.sum() <= lp.sum() * (1 + 1e-9) + LP_TOL_N


def test_motor_budget_binds_and_is_named():
    params = PARAMS.with_overrides({"hydraulics.motor_torque_max_Nm": 20.0})
    result = Allocator(params, rate_limit=False).allocate(np.array([35.0, 20.0]))
    assert result.method is Method.ACTIVE_SET
    assert result.motor_saturated and result.binding == (Limit.MOTOR_TORQUE, Limit.MOTOR_TORQUE)
    assert result.motor_torque_Nm == pytest.approx(20.0, rel=1e-12)
    assert np.all(result.error_Nm < 0)  # both joints fall short
    # the least-error split weights each joint by r²: a Lagrange check on the budget line
    r = np.asarray(PARAMS.joint_pulley_radius_m)
    # d(cost)/d(d_j) = 2 r_j e_j must be equal for both joints (both driving forces on slope +1 pieces)
    grad = 2 * r * result.error_Nm
    assert grad[0] == pytest.approx(grad[1], rel=1e-9)


def test_clutch_limit_named_when_unreachable():
    result = Allocator(PARAMS, rate_limit=False).allocate(np.array([45.0, -30.0]))
    assert result.binding == (Limit.CLUTCH_TORQUE, Limit.CLUTCH_TORQUE)
    assert result.saturation == (Limit.CLUTCH_TORQUE, None, None, Limit.CLUTCH_TORQUE)
    np.testing.assert_allclose(result.tau_Nm, [1, -1] * HydraulicChain.from_params(PARAMS).capacity_Nm())
    strong = PARAMS.with_overrides({"hydraulics.clutch_torque_max_Nm": 40.0})
    result = Allocator(strong, rate_limit=False).allocate(np.array([50.0, 0.0]))
    assert result.binding == (Limit.LINE_PRESSURE, None)
    assert result.pressure_Pa[0] == pytest.approx(3.1e6)


# -- OSQP backend -----------------------------------------------------------------------------
def test_osqp_agrees_with_the_closed_form_on_a_smooth_trajectory():
    """Both apply (no binding budget): OSQP (warm-started, + exact step) equals the closed form."""
    problem = alloc.AllocationProblem(PARAMS, None, 0.0)
    tick = alloc.OsqpTick(problem)
    alpha = rate_limit_fraction(1 / 1500, 0.010)
    t = np.arange(600) / 1500
    tau = np.c_[30 * np.sin(2 * np.pi * 2 * t), 20 * np.cos(2 * np.pi * 3 * t)]
    previous = None
    for x in tau:
        lo, hi = problem.rate_box(previous, alpha)
        exact = closed_form_forces(x, problem.radius, lo, hi, problem.sum_min)
        osqp_force, iterations = tick.solve(x, lo, hi)
        np.testing.assert_allclose(osqp_force, exact, atol=1e-6)
        assert iterations > 0
        previous = exact


def test_osqp_backend_returns_only_exact_answers():
    params = PARAMS.with_overrides({"hydraulics.motor_torque_max_Nm": 20.0})
    rng = np.random.default_rng(7)
    tau = rng.uniform(-1, 1, size=(60, 2)) * [45.0, 30.0]
    a = Allocator(params, rate_limit=False, backend=Backend.OSQP)
    b = Allocator(params, rate_limit=False)
    methods = set()
    for x in tau:
        ra, rb = a.allocate(x), b.allocate(x)
        np.testing.assert_allclose(ra.force_N, rb.force_N, atol=1e-6)
        methods.add(ra.method)
    assert Method.OSQP in methods


# -- batch ------------------------------------------------------------------------------------
def _trajectory(n=900, scale=1.0):
    t = np.arange(n) / 1500
    tau = scale * np.c_[30 * np.sin(2 * np.pi * 1.5 * t), 20 * np.cos(2 * np.pi * 2 * t)]
    return t, tau


def test_batch_vectorised_equals_per_tick_allocator():
    t, tau = _trajectory()
    batch = allocate_batch(PARAMS, tau, t)
    assert set(batch.method) == {Method.CLOSED_FORM}
    allocator = Allocator(PARAMS)
    ticks = np.array([allocator.allocate(x).force_N for x in tau])
    np.testing.assert_allclose(batch.force_N, ticks, atol=1e-9)
    assert np.abs(batch.error_Nm).max() <= 1e-9
    assert batch.force_N.shape == (len(t), 4) and batch.tau_Nm.shape == (len(t), 2)
    assert not batch.violations()


def test_batch_coupled_paths_agree_with_per_tick_and_osqp():
    params = PARAMS.with_overrides({"hydraulics.motor_torque_max_Nm": 22.0})
    t, tau = _trajectory(600, scale=1.25)
    exact = allocate_batch(params, tau, t)
    assert Method.ACTIVE_SET in exact.method
    allocator = Allocator(params)
    np.testing.assert_allclose(exact.force_N, [allocator.allocate(x).force_N for x in tau], atol=1e-9)
    osqp = allocate_batch(params, tau, t, backend=Backend.OSQP)
    np.testing.assert_allclose(osqp.force_N, exact.force_N, atol=1e-6)
    assert Method.OSQP in osqp.method
    assert np.all(exact.motor_torque_Nm <= 22.0 * (1 + 1e-12))
    # a step the clutch lag cannot follow: the causal path is taken and the error is the lag's
    step = np.where(t[:, None] > 0.1, [35.0, 0.0], [0.0, 0.0])
    lagged = allocate_batch(PARAMS, step, t)
    assert np.abs(lagged.error_Nm).max() > 1.0
    assert lagged.rate_limited_error_Nm > 1.0
    free = allocate_batch(PARAMS, step, t, rate_limit=False)
    assert np.abs(free.error_Nm).max() <= 1e-9


def test_batch_peaks_and_violations():
    t, tau = _trajectory(300)
    tau = tau.copy()
    tau[200] = [46.0, 0.0]  # needs 46 / 0.0219 + 33.55 = 2132 N = 3.18 MPa, 15.7 N·m clutch torque
    batch = allocate_batch(PARAMS, tau, t, rate_limit=False)
    violations = batch.violations()
    assert all(isinstance(v, Violation) for v in violations)
    by_limit = {v.limit: v for v in violations}
    assert set(by_limit) == {Limit.LINE_PRESSURE, Limit.CLUTCH_TORQUE}
    r1 = PARAMS.joint_pulley_radius_m[0]
    needed = 46.0 / r1 + 50e3 * 671e-6
    assert by_limit[Limit.LINE_PRESSURE].value == pytest.approx(needed / 671e-6)
    assert by_limit[Limit.LINE_PRESSURE].where == "shoulder+ cylinder"
    assert by_limit[Limit.CLUTCH_TORQUE].time_s == pytest.approx(t[200])
    assert by_limit[Limit.CLUTCH_TORQUE].bound == 14.0
    peaks = {(p.limit, p.where): p for p in batch.peaks()}
    assert peaks[(Limit.MOTOR_TORQUE, "motor")].margin > 0
    assert peaks[(Limit.CLUTCH_TORQUE, "shoulder+ clutch")].margin < 0
    assert batch.binding[200, 0] == "clutch_torque"
    motor = PARAMS.with_overrides({"hydraulics.motor_torque_max_Nm": 15.0})
    both = allocate_batch(motor, np.array([[30.0, 20.0]]), np.array([0.0]))
    assert {v.limit for v in both.violations()} == {Limit.MOTOR_TORQUE}


def test_plot_allocation_names_its_capacities_beside_the_data(tmp_path, monkeypatch):
    from plot_record import record_figures

    from srl_planner.report import actuation_plots

    figures = record_figures(monkeypatch, actuation_plots)
    t, tau = _trajectory(200)
    batch = allocate_batch(PARAMS, tau, t)
    path = plot_allocation(batch, t, str(tmp_path / "alloc.png"))
    with open(path, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    (figure,) = figures
    pressure, torque = figure["axes"]
    assert "pressure rating 3.1 MPa" in pressure["labels"]
    assert "clutch capacity 14 N·m" in torque["labels"] and "motor capacity / 4 (30 N·m / 4)" in torque["labels"]
    assert not pressure["legend_over_data"] and not torque["legend_over_data"], "a legend covers the plotted area"


# -- bad input ------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_torque_is_an_error(bad):
    allocator = Allocator(PARAMS)
    with pytest.raises(InputError, match=r"tau_Nm\[1\]"):
        allocator.allocate(np.array([1.0, bad]))
    with pytest.raises(InputError, match=r"tau_Nm\[3, 0\]"):
        allocate_batch(PARAMS, np.array([[0.0, 0.0]] * 3 + [[bad, 0.0]]), np.arange(4) / 1500)


def test_bad_shapes_and_times_are_errors():
    allocator = Allocator(PARAMS)
    with pytest.raises(InputError, match="shape"):
        allocator.allocate(np.zeros(3))
    with pytest.raises(InputError, match="t_s"):
        allocate_batch(PARAMS, np.zeros((3, 2)), np.array([0.0, 0.1, 0.1]))
    with pytest.raises(InputError, match="t_s"):
        allocate_batch(PARAMS, np.zeros((3, 2)), np.zeros(2))
    with pytest.raises(InputError, match="dt_s"):
        Allocator(PARAMS, dt_s=0.0)
    with pytest.raises(InputError, match="force_N"):
        allocator.reset(np.full(4, 1e5))


def test_bad_parameters_are_errors():
    with pytest.raises(ParameterError, match="min_pressure_Pa"):
        Allocator(PARAMS, preload_Pa=3.2e6)
    with pytest.raises(ParameterError, match="min_pressure_Pa"):
        allocate_batch(PARAMS, np.zeros((1, 2)), np.zeros(1), preload_Pa=-5.0)
    with pytest.raises(ParameterError, match="cocontraction_Pa"):
        Allocator(PARAMS, cocontraction_Pa=-1.0)
    with pytest.raises(ParameterError, match="cocontraction_Pa"):
        Allocator(PARAMS, cocontraction_Pa=5e6)
    with pytest.raises(ParameterError, match="slave_area_m2"):
        PARAMS.with_overrides({"hydraulics.slave_area_m2": 0.0})


def test_results_are_read_only():
    result = Allocator(PARAMS).allocate(np.array([10.0, 5.0]))
    with pytest.raises(ValueError):
        result.force_N[0] = 0.0
    demand = np.array([10.0, 5.0])
    allocator = Allocator(PARAMS, rate_limit=False)
    result = allocator.allocate(demand)
    demand[0] = 99.0
    assert result.tau_demand_Nm[0] == 10.0


def test_budget_holds_when_one_joint_demands_exactly_the_whole_budget():
    """The shoulder's demand fills the motor budget exactly and the elbow asks for a hair more:
    the budget is a hard limit (a candidate 6e-10 relative above it once won on its lower cost)."""
    r = np.array([0.0219, 0.014])
    budget = 1214.01596  # [N] sum of the four forces; each cylinder capped at the same force
    for tau_elbow in (1e-8, -5e-9):
        F = alloc.coupled_forces(
            np.array([r[0] * budget, tau_elbow]), r, np.zeros(4), np.full(4, budget), np.zeros(2), budget
        )
        assert F.sum() <= budget * (1 + 1e-12)
        assert np.sign(F[2] - F[3]) == np.sign(tau_elbow)  # the elbow still gets its share, inside the budget


def test_a_peak_is_never_below_what_the_allocation_writes():
    """A 10 ms torque pulse: the clutch lag's rate limit holds the antagonist line above what the demand needs
    when the pulse ends, so the line carries more than needed there. The peaks are of the larger (what the
    trajectory file shows), and the allocation still breaks no limit."""
    t = np.arange(0.0, 0.1, 1.0 / 1500.0)
    tau = np.zeros((t.size, 2))
    tau[(t >= 0.02) & (t < 0.03), 0] = 20.0
    tau[(t >= 0.03) & (t < 0.04), 0] = -20.0
    batch = allocate_batch(PARAMS, tau, t)
    needed = batch.chain.pressure_Pa(batch.needed_force_N)
    assert np.any(batch.pressure_Pa > needed * (1 + 1e-9))  # the case: the lines carry more than needed
    peaks = {(p.limit, p.where): p for p in batch.peaks()}
    for i, name in enumerate(CYLINDERS):
        row = peaks[(Limit.LINE_PRESSURE, f"{name} cylinder")]
        assert row.peak == pytest.approx(max(needed[:, i].max(), batch.pressure_Pa[:, i].max()), rel=1e-12)
        assert row.peak >= batch.pressure_Pa[:, i].max()
    assert not batch.violations()


def test_the_motor_peak_is_of_one_ticks_sum_never_of_each_lines_larger_value():
    """A shoulder torque reversal under a constant elbow torque: the old line is still high (the clutch lag) while
    the new one is low. The motor carries one tick's sum of the lines: 22 N·m needed, 24.6 N·m allocated, both
    within its 30 N·m; the sum of each line's larger value (30.2 N·m) is no tick's and no violation."""
    t = np.arange(0.0, 0.1, 1.0 / 1500.0)
    tau = np.zeros((t.size, 2))
    tau[(t >= 0.02) & (t < 0.03), 0] = 31.25
    tau[(t >= 0.03) & (t < 0.06), 0] = -31.25
    tau[:, 1] = 20.0
    batch = allocate_batch(PARAMS, tau, t)
    motor = next(p for p in batch.peaks() if p.limit is Limit.MOTOR_TORQUE)
    needed = batch.chain.clutch_torque_Nm(batch.needed_force_N).sum(axis=1)
    assert motor.peak == pytest.approx(max(needed.max(), batch.motor_torque_Nm.max()), rel=1e-12)
    assert motor.peak < 30.0 and not batch.violations()
