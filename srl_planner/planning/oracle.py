"""The NLP's derivative functions assembled from per-knot SX derivatives (no whole-graph expansion).

The transcription's NLP (:mod:`.transcription`) is a sum of per-knot pieces: knot ``k < N`` sees
only its window ``y_k`` (its stage variables and the next knot's state: 10 + 6, relaxed 18 + 14
with the slacks' copies in the state), the last knot its state (and, relaxed, the slacks'
penalty). So every derivative the solver needs is a sum of per-knot derivatives scattered into
the global vector or matrix (overlapping entries summed):

- ``grad f = sum_k A_k grad c_k(y_k)``,
- ``jac g``: knot ``k``'s rows hold ``d g_k / d y_k``,
- ``hess L = sum_k A_k hess (sigma c_k + lam_k . g_k)(y_k) A_k^T``.

Each per-knot derivative is one SX function per role, differentiated symbolically once (its size
does not depend on the horizon) and mapped over the knots of its role; the scatter is one constant
sparse matrix per output. The result is the ``nlp_*`` family of functions CasADi's solvers call
(the names and signatures of ``Function.generate_dependencies``), so it can be compiled to C
(:mod:`.compiled`). The per-knot functions of a role (:class:`LocalStage`) can also come compiled
already, as external functions (:mod:`.stage_library`): the horizon's assembly then holds calls
to them and no derivative code of its own. The parameters' gradient (``nlp_grad``) is assembled
from per-knot gradients too, so no step needs CasADi's AD through the per-knot functions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.symbolic import SymbolicArm
from .config import TranscriptionConfig
from .layout import KNOT, STATE_SIZE, global_layout, stage_layout, state_size
from .transcription import StageKey, knot_functions, last_knot, role_runs, slack_penalty, stage_function, stage_keys

__all__ = ["ORACLE_NAMES", "LOCAL_KINDS", "LocalStage", "local_stage", "build_oracle"]

ORACLE_NAMES = ("nlp", "nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l", "nlp_grad")
LOCAL_KINDS = ("value", "grad", "jac", "hess", "grad_p")
"""The per-knot functions of a stage key, with the inputs ``(y, pk, pg)`` (``hess``, ``grad_p``: also
``sigma, lam``): ``value -> (c, g)``, ``grad -> dc/dy``, ``jac -> nonzeros of dg/dy``,
``hess -> (dL/dy, nonzeros of d²L/dy²)``, ``grad_p -> (dL/dpk, dL/dpg)`` with ``L = sigma c + lam . g``."""


@dataclass(frozen=True)
class LocalStage:
    """The per-knot functions of one stage key and the constant structure of their outputs.

    Attributes:
        functions: :data:`LOCAL_KINDS` -> function (SX, or an external of :mod:`.stage_library`).
        jac: (rows, cols) of the Jacobian's nonzeros in the window.
        hess: (rows, cols) of the Hessian's nonzeros (upper triangle for IPOPT).
        lb, ub: the rows' constant bounds.
    """

    functions: dict[str, ca.Function]
    jac: tuple[np.ndarray, np.ndarray]
    hess: tuple[np.ndarray, np.ndarray]
    lb: np.ndarray
    ub: np.ndarray


def local_stage(
    config: TranscriptionConfig, sym: SymbolicArm, key: StageKey, triu: bool, prefix: str = ""
) -> LocalStage:
    """Per-knot SX functions of one stage key: value, cost gradient, constraint Jacobian, Hessian, parameter gradient.

    ``prefix`` starts every function's name (compiled stages: names unique across libraries).
    """
    G = global_layout(sym.design_size)
    last = key.last
    stage, lb, ub = stage_function(config, sym, key)
    _, cost = knot_functions(config, sym)
    nz, nx = stage_layout(config.relaxed).size, state_size(config.relaxed)
    y = ca.SX.sym("y", nx if last else nz + nx)
    pk = ca.SX.sym("pk", KNOT.size)
    pg = ca.SX.sym("pg", G.size)
    if last:
        z = last_knot(y)
        g = stage(z, pk, pg)
    else:
        z = y[:nz]
        g = stage(z, y[nz:], pk, pg)
    c = cost(z, pk, pg)
    if last and config.relaxed:
        c += slack_penalty(config, G, pg, y[STATE_SIZE:])
    sigma = ca.SX.sym("sigma")
    lam = ca.SX.sym("lam", g.shape[0])
    lag = sigma * c + ca.dot(lam, g)
    jac = ca.jacobian(g, y)
    # The exact Hessian of the Lagrangian: a Gauss-Newton one (the cost's alone) solved the free reach in as
    # many iterations but the contact holds in more (100-knot hold 5 against 4, the panel hold 16 against 12).
    hess, grad_lag = ca.hessian(lag, y)
    hr, hc = (np.array(v, dtype=np.int64) for v in hess.sparsity().get_triplet())
    hnz = hess.nonzeros()
    if triu:  # the upper triangle (the window's order is the global order)
        keep = np.flatnonzero(hr <= hc)
        hr, hc, hnz = hr[keep], hc[keep], [hnz[i] for i in keep]
    jr, jc = (np.array(v, dtype=np.int64) for v in jac.sparsity().get_triplet())
    args = [y, pk, pg]
    tag = prefix + stage.name()[len("stage_") :]
    fns = {
        "value": ca.Function(f"value_{tag}", args, [c, g]),
        "grad": ca.Function(f"grad_f_{tag}", args, [ca.gradient(c, y)]),
        "jac": ca.Function(f"jac_g_{tag}", args, [ca.vertcat(*jac.nonzeros())]),
        "hess": ca.Function(f"hess_l_{tag}", [*args, sigma, lam], [grad_lag, ca.vertcat(*hnz)]),
        "grad_p": ca.Function(f"grad_p_{tag}", [*args, sigma, lam], [ca.gradient(lag, pk), ca.gradient(lag, pg)]),
    }
    return LocalStage(fns, (jr, jc), (hr, hc), lb, ub)


def _scatter(n_rows: int, rows: np.ndarray, n_cols: int) -> ca.DM:
    """Constant 0/1 matrix (n_rows x n_cols) adding local entry ``i`` into global entry ``rows[i]``."""
    return ca.DM(ca.Sparsity.triplet(n_rows, n_cols, rows.tolist(), list(range(n_cols))), 1.0)


def build_oracle(
    config: TranscriptionConfig, sym: SymbolicArm, plugin: str, stages: Callable[[StageKey], LocalStage] | None = None
) -> tuple[dict[str, ca.Function], np.ndarray, np.ndarray]:
    """The ``nlp_*`` functions of ``config`` for ``plugin`` (names :data:`ORACLE_NAMES`), the constraint bounds.

    IPOPT takes ``nlp_grad_f -> (f, grad)`` and the upper triangle of the Hessian; fatrop
    ``nlp_grad_f -> grad`` and ``nlp_hess_l -> (grad of L, full Hessian)`` (CasADi's own names).
    ``stages``: the :class:`LocalStage` of a stage key (default: :func:`local_stage`'s SX functions).
    """
    triu = plugin == "ipopt"
    if stages is None:
        stages = lambda key: local_stage(config, sym, key, triu)  # noqa: E731
    G = global_layout(sym.design_size)
    N = config.n_intervals
    nz, nx = stage_layout(config.relaxed).size, state_size(config.relaxed)
    nw = nz * N + nx
    x = ca.MX.sym("x", nw)
    p = ca.MX.sym("p", G.size + KNOT.size * (N + 1))
    lam_f = ca.MX.sym("lam_f")
    pg = p[: G.size]
    PK = ca.reshape(p[G.size :], KNOT.size, N + 1)
    Z = ca.reshape(x[: nz * N], nz, N)
    xN = x[nz * N :]
    Y = ca.vertcat(Z, ca.horzcat(Z[:nx, 1:], xN))  # column k: the window y_k
    keys = stage_keys(config)  # as the transcription maps its stages
    pieces = [(a, b, keys[a]) for a, b in role_runs(keys[:N])] + [(N, N + 1, keys[N])]
    cache: dict = {}
    ng = 0
    rows_of = []  # (first row, row count) of each piece
    for a, b, key in pieces:
        if key not in cache:
            cache[key] = stages(key)
        m = cache[key].lb.size
        rows_of.append((ng, m))
        ng += m * (b - a)
    lam_g = ca.MX.sym("lam_g", ng)
    f_parts, g_parts, grad_parts, jac_parts, hg_parts, h_parts = [], [], [], [], [], []
    gpk_parts, gpg = [], 0
    grad_idx, jac_r, jac_c, h_r, h_c, lbg, ubg = [], [], [], [], [], [], []
    for (a, b, key), (row0, m) in zip(pieces, rows_of, strict=True):
        last = key.last
        local = cache[key]
        fns, (jr, jc), (hr, hc), lb, ub = local.functions, local.jac, local.hess, local.lb, local.ub
        n = b - a
        yy = xN if last else Y[:, a:b]
        pk, pgs = PK[:, a:b], ca.repmat(pg, 1, n)
        lam = ca.reshape(lam_g[row0 : row0 + m * n], m, n)
        mapped = {k: (fn if last else fn.map(n)) for k, fn in fns.items()}
        c, g = mapped["value"](yy, pk, pgs)
        f_parts.append(ca.sum2(c))
        g_parts.append(ca.vec(g))
        grad_parts.append(ca.vec(mapped["grad"](yy, pk, pgs)))
        jac_parts.append(ca.vec(mapped["jac"](yy, pk, pgs)))
        hg, hnz = mapped["hess"](yy, pk, pgs, ca.repmat(lam_f, 1, n), lam)
        hg_parts.append(ca.vec(hg))
        h_parts.append(ca.vec(hnz))
        gpk, gpg_piece = mapped["grad_p"](yy, pk, pgs, ca.repmat(lam_f, 1, n), lam)
        gpk_parts.append(ca.vec(gpk))  # the pieces come in knot order, as the knots' parameters in p
        gpg = gpg + ca.sum2(gpg_piece)
        width = nx if last else nz + nx
        for i, k in enumerate(range(a, b)):
            where = nz * k + np.arange(width)  # local -> global variable
            grad_idx.append(where)
            jac_r.append(row0 + i * m + jr)
            jac_c.append(where[jc])
            h_r.append(where[hr])
            h_c.append(where[hc])
        lbg.append(np.tile(lb, n))
        ubg.append(np.tile(ub, n))
    gi = np.concatenate(grad_idx)
    f = ca.sum1(ca.vertcat(*f_parts))
    g = ca.vertcat(*g_parts)
    grad_f = ca.mtimes(_scatter(nw, gi, gi.size), ca.vertcat(*grad_parts))
    grad_lag = ca.mtimes(_scatter(nw, gi, gi.size), ca.vertcat(*hg_parts))
    jr, jc = np.concatenate(jac_r), np.concatenate(jac_c)
    jac = _assemble(ng, nw, jr, jc, ca.vertcat(*jac_parts))
    hr, hc = np.concatenate(h_r), np.concatenate(h_c)
    hess = _assemble(nw, nw, hr, hc, ca.vertcat(*h_parts))
    grad_p = ca.vertcat(gpg, *gpk_parts)
    fns = {
        "nlp": ca.Function("nlp", [x, p], [f, g], ["x", "p"], ["f", "g"]),
        "nlp_f": ca.Function("nlp_f", [x, p], [f], ["x", "p"], ["f"]),
        "nlp_g": ca.Function("nlp_g", [x, p], [g], ["x", "p"], ["g"]),
        "nlp_grad_f": ca.Function(
            "nlp_grad_f", [x, p], [f, grad_f] if triu else [grad_f], ["x", "p"],
            ["f", "grad_f_x"] if triu else ["grad_f_x"],
        ),
        "nlp_jac_g": ca.Function("nlp_jac_g", [x, p], [g, jac], ["x", "p"], ["g", "jac_g_x"]),
        "nlp_hess_l": ca.Function(
            "nlp_hess_l", [x, p, lam_f, lam_g], [hess] if triu else [grad_lag, hess], ["x", "p", "lam_f", "lam_g"],
            ["triu_hess_gamma_x_x"] if triu else ["grad_gamma_x", "hess_gamma_x_x"],
        ),
        "nlp_grad": ca.Function(  # the parameters' multipliers (rarely called)
            "nlp_grad", [x, p, lam_f, lam_g], [f, g, grad_lag, grad_p], ["x", "p", "lam_f", "lam_g"],
            ["f", "g", "grad_gamma_x", "grad_gamma_p"],
        ),
    }  # fmt: skip
    return fns, np.concatenate(lbg), np.concatenate(ubg)


def _assemble(n_rows: int, n_cols: int, rows: np.ndarray, cols: np.ndarray, values: ca.MX) -> ca.MX:
    """The sparse matrix with entries ``values`` at ``(rows, cols)`` (duplicates summed)."""
    keys = cols.astype(np.int64) * n_rows + rows
    unique, where = np.unique(keys, return_inverse=True)  # column-major order: CasADi's nonzero order
    sp = ca.Sparsity.triplet(n_rows, n_cols, (unique % n_rows).tolist(), (unique // n_rows).tolist())
    if unique.size == keys.size:  # no duplicates: a permutation
        order = np.empty(keys.size, dtype=np.int64)
        order[where] = np.arange(keys.size)
        return ca.MX(sp, values[order.tolist()])
    add = ca.DM(ca.Sparsity.triplet(unique.size, keys.size, where.tolist(), list(range(keys.size))), 1.0)
    return ca.MX(sp, ca.mtimes(add, values))
