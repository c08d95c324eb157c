"""One nlpsol call through the solver's buffer (``solve.call_solver``) against CasADi's keyword call."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from srl_planner.planning import solve

_QUIET = {
    "ipopt": {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"},
    "fatrop": {"print_time": False, "fatrop.print_level": 0, "structure_detection": "none"},
}


def _solver(plugin: str, max_iter: int | None = None) -> ca.Function:
    """min |x - p|² s.t. x0 + x1 in [lbg, ubg], x in [lbx, ubx] (3 variables, 3 parameters, 1 row)."""
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 3)
    options = dict(_QUIET[plugin])
    if max_iter is not None:
        options[f"{plugin}.max_iter"] = max_iter
    return ca.nlpsol("s", plugin, {"x": x, "p": p, "f": ca.sumsqr(x - p) + x[2] ** 4, "g": x[0] + x[1]}, options)


def _arguments(p=(1.0, 2.0, 3.0)) -> dict:
    return {
        "x0": np.zeros(3), "p": np.array(p), "lbx": np.full(3, -2.0), "ubx": np.full(3, 2.5),
        "lbg": np.array([-np.inf]), "ubg": np.array([2.0]),
    }  # fmt: skip


@pytest.mark.parametrize("plugin", ["ipopt", "fatrop"])
def test_buffered_call_is_the_keyword_call_bit_for_bit(plugin):
    buffered, keyword = _solver(plugin), _solver(plugin)
    for p in ((1.0, 2.0, 3.0), (0.5, -1.0, 0.2), (1.0, 2.0, 3.0)):
        args = _arguments(p)
        got = solve.call_solver(buffered, **args)
        want = keyword(**args)
        assert np.array_equal(got.x, np.array(want["x"]).ravel())
        assert got.objective == float(want["f"])
        for key in ("success", "iter_count", "return_status"):  # this call's, not accumulated over calls
            assert got.stats[key] == keyword.stats()[key], key
    assert solve._BUFFERS.get(buffered) is not None  # the buffer is kept with its solver


def test_buffered_call_reports_this_call_failure():
    solver = _solver("ipopt", max_iter=1)
    failed = solve.call_solver(solver, **_arguments())
    assert not failed.stats["success"] and failed.stats["return_status"] == "Maximum_Iterations_Exceeded"
    ok = solve.call_solver(_solver("ipopt"), **_arguments())
    assert ok.stats["success"]
    np.testing.assert_allclose(ok.x[:2].sum(), 2.0, atol=1e-8)  # the row x0 + x1 <= 2 is active


def test_ill_posed_bounds_raise_as_the_keyword_call_does():
    solver = _solver("ipopt")
    args = _arguments() | {"lbx": np.array([1.0, -2.0, -2.0]), "ubx": np.array([0.0, 2.5, 2.5])}
    with pytest.raises(RuntimeError, match="LBX"):
        solve.call_solver(solver, **args)
    with pytest.raises(RuntimeError):
        solver(**args)
    assert solve.call_solver(solver, **_arguments()).stats["success"]  # the buffer still works afterwards


def test_arguments_not_of_the_solver_size_take_the_keyword_call():
    solver = _solver("ipopt")
    args = _arguments() | {"lbx": -2.0, "ubx": 2.5}  # scalars, broadcast by CasADi
    got = solve.call_solver(solver, **args)
    assert np.array_equal(got.x, solve.call_solver(solver, **_arguments()).x)
    too_long = _arguments() | {"x0": np.zeros(4)}  # never read past by the buffer: CasADi rejects it
    with pytest.raises(RuntimeError):
        solve.call_solver(solver, **too_long)
    with pytest.raises(TypeError, match="lam_x0"):
        solve.call_solver(solver, lam_x0=np.zeros(3), **_arguments())


def test_non_contiguous_and_integer_arguments_are_read_as_float64():
    solver = _solver("ipopt")
    args = _arguments() | {"p": np.array([1, 2, 3]), "x0": np.zeros(6)[::2]}
    assert np.array_equal(solve.call_solver(solver, **args).x, solve.call_solver(solver, **_arguments()).x)


def test_a_non_finite_solution_is_never_a_success():
    """fatrop can report success with a NaN objective when a parameter is NaN; run_solver does not."""
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p")
    nlp = {"x": x, "p": p, "f": ca.sumsqr(x - p), "g": x[0] + x[1]}
    solver = ca.nlpsol("s", "fatrop", nlp, _QUIET["fatrop"])
    inf = np.full(3, np.inf)
    bounds = (-inf, inf, np.array([-np.inf]), np.array([np.inf]))
    nan = solve.call_solver(solver, x0=np.zeros(3), p=np.array([np.nan]), lbx=bounds[0], ubx=bounds[1],
                            lbg=bounds[2], ubg=bounds[3])  # fmt: skip
    assert not np.isfinite(nan.objective)
    run = solve.run_solver(solver, "fatrop", np.zeros(3), np.array([np.nan]), *bounds)
    assert not run.success
    if nan.stats["success"]:  # fatrop's own word (this build: success): the status says why it is not one
        assert "non-finite solution" in run.status
    ok = solve.run_solver(solver, "fatrop", np.zeros(3), np.array([1.0]), *bounds)
    assert ok.success and np.isfinite(ok.objective)
    np.testing.assert_allclose(ok.x, 1.0, atol=1e-8)


def test_a_matrix_argument_takes_the_keyword_call():
    """A parameter given as a matrix is read column by column, as CasADi's keyword call reads it."""
    x, P = ca.SX.sym("x", 6), ca.SX.sym("p", 2, 3)
    solver = ca.nlpsol("m", "ipopt", {"x": x, "p": P, "f": ca.sumsqr(x - ca.vec(P))}, _QUIET["ipopt"])
    p = np.arange(6.0).reshape(2, 3)
    got = solve.call_solver(solver, x0=np.zeros(6), p=p, lbx=np.full(6, -9.0), ubx=np.full(6, 9.0),
                            lbg=np.zeros(0), ubg=np.zeros(0))  # fmt: skip
    np.testing.assert_allclose(got.x, p.ravel(order="F"), atol=1e-8)


def test_a_solver_called_from_inside_its_own_call_does_not_share_its_memory():
    """A callback that solves the same solver again: the inner call takes the keyword call (one buffer, one
    solver memory); run apart, as sharing the memory would crash the process."""
    import subprocess
    import sys

    script = """
import casadi as ca, numpy as np
from srl_planner.planning import solve
q = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}
def args(p): return dict(x0=np.zeros(3), p=np.array(p, float), lbx=np.full(3, -2.0), ubx=np.full(3, 2.5),
                         lbg=np.array([-np.inf]), ubg=np.array([2.0]))
class Inner(ca.Callback):
    def __init__(self):
        ca.Callback.__init__(self); self.reenter = False; self.inner = []; self.construct("inner", {"enable_fd": True})
    def get_n_in(self): return 1
    def get_n_out(self): return 1
    def get_sparsity_in(self, i): return ca.Sparsity.dense(3, 1)
    def eval(self, arg):
        if self.reenter and len(self.inner) < 3:  # the outer solve's first evaluations run the solver again
            self.reenter = False
            self.inner.append(solve.call_solver(S, **args([0.5, -1.0, 0.2])))
            self.reenter = True
        return [ca.sumsqr(arg[0])]
cb = Inner()
x, p = ca.MX.sym("x", 3), ca.MX.sym("p", 3)
nlp = {"x": x, "p": p, "f": ca.sumsqr(x - p) + 1e-3 * cb(x), "g": x[0] + x[1]}
S, twin = ca.nlpsol("s", "ipopt", nlp, q), ca.nlpsol("twin", "ipopt", nlp, q)
alone = np.array(twin(**args([1.0, 2.0, 3.0]))["x"]).ravel()
cb.reenter = True
outer = solve.call_solver(S, **args([1.0, 2.0, 3.0]))
cb.reenter = False
assert outer.stats["success"] and cb.inner and all(r.stats["success"] for r in cb.inner)
assert np.array_equal(outer.x, alone), (outer.x, alone)
print("ok", len(cb.inner))
assert len(cb.inner) == 3
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("ok")
