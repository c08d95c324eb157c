"""Design exploration: evaluation, local pool, Dask distributed, agreement with `check`."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from srl_planner.core.errors import InputError, ParameterError
from srl_planner.design.pool import run_sweep
from srl_planner.design.sweep import Evaluator, default_sweep, evaluate_design, format_table, grid_sweep
from srl_planner.report.plots import plot_coverage

TASKS = Path(__file__).resolve().parents[1] / "tasks"
STATIC_FAILURES = ("too_much_force", "wall_out_of_reach", "contact_above_range", "heavy_panel_friction")
DESIGNS = [{}, {"arm.link1_length_m": 0.35}, {"hydraulics.pressure_rating_Pa": 2.5e6}]


@pytest.fixture(scope="module")
def paths():
    return sorted(TASKS.glob("*.toml"))


@pytest.fixture(scope="module")
def in_process(paths):
    return run_sweep(DESIGNS, paths, evaluator=Evaluator.STATICS, workers=1, progress=False)


def test_statics_evaluator_is_a_necessary_condition(paths):
    row = evaluate_design({}, paths, Evaluator.STATICS)
    verdict = dict(zip(row.tasks, row.feasible, strict=True))
    expected = dict(zip(row.tasks, row.expected, strict=True))
    for name, ok in expected.items():
        if ok:
            assert verdict[name], f"{name} is expected feasible but fails the static check"
    for name in STATIC_FAILURES:
        if name in verdict:
            assert not verdict[name], name
    assert row.worst_margin["joint_torque"] > 0.0  # the feasible tasks keep torque margin
    assert not row.errors


def test_design_changes_move_the_margins(in_process):
    default, short, weak = in_process
    assert short.n_feasible < default.n_feasible  # a 0.35 m upper link loses reach
    assert short.worst_margin["reach"] < default.worst_margin["reach"]
    # A 2.5 MPa diaphragm makes the line pressure, not the rated torque, the binding joint limit.
    assert "line_pressure" in weak.worst_margin and "line_pressure" not in default.worst_margin


def test_local_pool_matches_in_process(paths, in_process):
    stream = io.StringIO()
    rows = run_sweep(DESIGNS, paths, evaluator=Evaluator.STATICS, workers=2, stream=stream)
    assert [r.feasible for r in rows] == [r.feasible for r in in_process]
    assert [r.worst_margin for r in rows] == [r.worst_margin for r in in_process]
    assert "3/3 designs" in stream.getvalue()


def test_distributed_local_cluster_matches_in_process(paths, in_process):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        rows = run_sweep(
            DESIGNS, paths, evaluator=Evaluator.STATICS, scheduler=cluster.scheduler_address, progress=False
        )
        with distributed.Client(cluster) as client:
            again = run_sweep(DESIGNS[:1], paths, evaluator=Evaluator.STATICS, client=client, progress=False)
    assert [r.to_json()["feasible"] for r in rows] == [r.to_json()["feasible"] for r in in_process]
    assert [r.overrides for r in rows] == DESIGNS
    assert again[0].feasible == in_process[0].feasible


def test_table_plot_and_sweeps(in_process, tmp_path):
    text = format_table(in_process)
    assert text.splitlines()[2].startswith("default")
    assert plot_coverage(in_process, tmp_path / "coverage.png").stat().st_size > 1000
    sweep = default_sweep()
    assert sweep[0] == {} and all(len(d) == 1 for d in sweep[1:])
    assert grid_sweep({"a.b": [1, 2], "c.d": [3]}) == [{"a.b": 1, "c.d": 3}, {"a.b": 2, "c.d": 3}]
    json.dumps([r.to_json() for r in in_process])


def test_bad_designs(paths):
    with pytest.raises(ParameterError, match="arm.bogus_m"):
        evaluate_design({"arm.bogus_m": 1.0}, paths[:1], Evaluator.STATICS)
    with pytest.raises(InputError, match="at least one design"):
        run_sweep([], paths)
    from srl_planner.cli import main

    assert main(["explore", str(paths[0]), "--evaluator", "statics", "--vary", "arm.link1_length_m=0.4,x"]) == 2


def test_cli_explore_json(paths, capsys):
    from srl_planner.cli import main

    code = main(
        [
            "explore",
            *map(str, paths[:3]),
            "--evaluator",
            "statics",
            "--workers",
            "1",
            "--json",
            "--vary",
            "arm.link2_length_m=0.4,0.5",
            "--no-progress",
        ]
    )
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert [r["overrides"] for r in doc["rows"]] == [{}, {"arm.link2_length_m": 0.4}, {"arm.link2_length_m": 0.5}]


def test_a_solver_failure_is_recorded_not_fatal(monkeypatch):
    from srl_planner.pipeline import Pipeline

    def broken(self, task, **options):
        raise RuntimeError("Error calling FatropInterface::init for 'plan'\nmore detail")

    monkeypatch.setattr(Pipeline, "plan", broken)
    row = evaluate_design({}, [TASKS / "light_panel_hold.toml"], Evaluator.PIPELINE)
    assert row.feasible == (False,) and row.expected == (True,)
    assert row.errors == {"light_panel_hold": "RuntimeError: Error calling FatropInterface::init for 'plan'"}
    assert "error: default: light_panel_hold: RuntimeError" in format_table([row])


def test_a_tied_worst_margin_keeps_the_earlier_task_and_the_least_value():
    from srl_planner.design.sweep import _MARGIN_TIE, _Worst

    worst = _Worst()
    worst.note("joint_range", 0.25, "first: shoulder")
    worst.note("joint_range", 0.25 - _MARGIN_TIE / 2, "second: shoulder")  # a tie
    assert worst.where == {"joint_range": "first: shoulder"} and worst.margin["joint_range"] == 0.25 - _MARGIN_TIE / 2
    for step in (1, 2, 3):  # a chain of ties, each within the tie of the last, moves beyond the first place's
        worst.note("joint_range", 0.25 - step * 0.6 * _MARGIN_TIE, f"chain {step}: shoulder")
    assert worst.where == {"joint_range": "chain 2: shoulder"}  # 1.2 ties below "first": a new place
    worst.note("joint_range", 0.2, "third: elbow")  # clearly worse
    assert worst.where == {"joint_range": "third: elbow"} and worst.margin["joint_range"] == 0.2
    violated = _Worst()  # a violated limit (margin -10, peak 11 times the bound): the tie scales with peak/bound
    violated.note("joint_torque", -10.0, "first: elbow")
    violated.note("joint_torque", -10.0 - 2.64e-6, "second: elbow")  # a re-solve's spread at this peak
    assert violated.where == {"joint_torque": "first: elbow"}


def test_workers_beyond_four_per_cpu_are_refused_with_the_range(paths, capsys):
    from srl_planner.cli import main
    from srl_planner.core.forked import cpu_count

    most = 4 * cpu_count()
    for workers in (0, most + 1, 100000):
        code = main(["explore", str(paths[0]), "--evaluator", "statics", "--workers", str(workers), "--no-progress"])
        err = capsys.readouterr().err.strip()
        assert code == 2
        assert err == f"srl-plan explore: error: --workers {workers}: must be between 1 and {most} (4 per CPU)"


def test_a_pool_never_outnumbers_the_designs(paths, in_process, monkeypatch):
    import multiprocessing

    def no_pool(*args, **kwargs):
        raise AssertionError("one design needs no pool")

    monkeypatch.setattr(multiprocessing, "get_context", no_pool)
    rows = run_sweep(DESIGNS[:1], paths, evaluator=Evaluator.STATICS, workers=8, progress=False)
    assert [(r.feasible, r.worst_margin) for r in rows] == [(r.feasible, r.worst_margin) for r in in_process[:1]]


def test_a_key_varied_twice_sweeps_the_values_of_both():
    from srl_planner.commands.explore import parse_vary

    grid = parse_vary(["arm.link1_length_m=0.4", "mount.forward_m=0.1,0.2", "arm.link1_length_m=0.5,0.4"])
    assert grid == {"arm.link1_length_m": [0.4, 0.5], "mount.forward_m": [0.1, 0.2]}
