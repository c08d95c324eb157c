"""``srl-plan actuator``: JSON keys, table, plots, ``--line`` overrides and bad input."""

from __future__ import annotations

import json
import re

import pytest

from srl_planner.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


PLOT_NAMES = ("actuator_bode.png", "actuator_tracking.png", "actuator_loops_bode.png", "actuator_pareto.png")


def _victim(out):
    return out.parent / f"{out.name}_victim.txt"


@pytest.fixture(scope="module")
def json_run(tmp_path_factory, run_cache):
    out = tmp_path_factory.mktemp("act")
    import contextlib
    import io

    from plot_record import record_figures

    from srl_planner.report import actuation_plots

    victim = _victim(out)
    victim.write_text("kept")
    (out / "actuator_pareto.png").symlink_to(victim)  # an earlier plot's name, a link to a file outside
    (out / "plan.json").write_text("another command's")
    buf = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(buf):
        mp.setenv("SRL_CACHE", run_cache)  # the bench gains tuned once per run, as a user's are once per machine
        figures = record_figures(mp, actuation_plots)
        code = main(["actuator", "--out", str(out), "--json"])
    return code, buf.getvalue(), out, {f["name"]: f["axes"] for f in figures}


def test_json_has_the_issue_keys(json_run):
    code, text, _, _ = json_run
    assert code == 0
    report = json.loads(text)  # exactly one JSON object: loads fails on trailing text
    assert set(report["bandwidth_Hz"]) == {"blocked", "compliant"}
    assert set(report["rise_time_s"]) == {"open_loop", "force_pi", "pressure_pi"}
    assert set(report["gain_margin_dB"]) == {"force_pi", "pressure_pi"}
    assert set(report["tracking_rms_N"]) == {"open_loop", "force_pi", "pressure_pi"}
    assert 0.0 < report["backdrive_force_ratio"] < 1.0
    assert abs(report["bandwidth_Hz"]["blocked"] / 25.4 - 1.0) < 0.1
    # the tuned loops' margins and figures
    for key in ("gain_margin_dB", "phase_margin_deg", "crossover_Hz", "kp", "ki"):
        assert set(report[key]) == {"force_pi", "pressure_pi"}, key
    assert set(report["overshoot_pct"]) == {"open_loop", "force_pi", "pressure_pi"}
    for loop in ("force_pi", "pressure_pi"):
        assert report["gain_margin_dB"][loop] >= 6.0 - 1e-3
        assert report["kp"][loop] == report["tuned_pi"][loop]["kp"]
        assert report["gain_margin_dB"][loop] == pytest.approx(
            report["tuned_pi"][loop]["gain_margin_eigenvalues_dB"], abs=0.1
        )
    assert abs(report["bandwidth_Hz"]["compliant"] / 6.5 - 1.0) < 0.1
    assert report["bandwidth_k2_force_Hz"]["compliant"] < report["bandwidth_Hz"]["compliant"]
    rise, rms = report["rise_time_s"], report["tracking_rms_N"]
    assert rise["force_pi"] < rise["open_loop"] and rms["force_pi"] < rms["open_loop"]
    to_90 = report["time_to_90pct_s"]
    assert set(to_90) == {"open_loop", "force_pi", "pressure_pi"}
    for loop, t90 in to_90.items():  # the delay before the force moves comes on top of the 10-90 % rise
        assert t90 > rise[loop] + 0.01, loop
    modes = report["load_mode"]
    assert modes["tight_pressure_loop"]["damping_ratio"] < modes["open_loop"]["damping_ratio"]


def test_plots_are_png(json_run):
    _, text, out, _ = json_run
    plots = json.loads(text)["plots"]
    assert len(plots) == 4  # line Bode, tracking, loop Bode with margins, Pareto front
    for p in plots:
        with open(p, "rb") as fh:
            assert fh.read(8) == PNG_MAGIC
        assert str(out) in p


def test_json_times_are_rounded_to_the_microsecond_like_plan_json(json_run):
    _, text, _, _ = json_run
    report = json.loads(text)
    times = list(report["rise_time_s"].values()) + [
        p["rise_time_s"] for front in report["pareto_rise_time_vs_gain_margin"].values() for p in front
    ]
    assert len(times) > 10 and all(isinstance(t, float) for t in times)
    for t in times:
        assert t == round(t, 6), t  # no 0.05199999999999999
        samples = t * 1500.0  # rise times are whole controller samples (1/1500 s), up to the rounding
        assert abs(samples - round(samples)) < 1500.0 * 5e-7 + 1e-9, t
    assert re.findall(r'time_s": -?\d+\.\d{7,}', text) == []


def test_bode_plots_name_the_margins_and_bandwidths_they_mark(json_run):
    _, text, _, figures = json_run
    report = json.loads(text)
    # the loop Bode: one column per loop, magnitude axes first (row-major), then phase
    magnitude, phase = figures["actuator_loops_bode.png"][:2], figures["actuator_loops_bode.png"][2:]
    for col, loop in enumerate(("force_pi", "pressure_pi")):
        t = report["tuned_pi"][loop]
        gm = f"gain margin {t['gain_margin_dB']:.1f} dB at {t['phase_crossover_Hz']:.2f} Hz"
        bw = f"closed-loop bandwidth {t['closed_loop_bandwidth_Hz']:.2f} Hz"
        pm = f"phase margin {t['phase_margin_deg']:.1f} deg at {t['crossover_Hz']:.2f} Hz"
        assert gm in magnitude[col]["labels"] and bw in magnitude[col]["labels"], magnitude[col]["labels"]
        assert pm in phase[col]["labels"], phase[col]["labels"]
    # the open line's Bode: the load-cell bandwidth of each output, and why it ends there
    line = figures["actuator_bode.png"]
    assert f"load-cell bandwidth {report['bandwidth_Hz']['blocked']:.2f} Hz (resonance peak" in line[0]["labels"][-1]
    assert line[1]["labels"][-1] == f"load-cell bandwidth {report['bandwidth_Hz']['compliant']:.2f} Hz (-3 dB)"


def test_table_with_stiffer_hose(tmp_path, capsys, json_run, planned_as_a_user):
    line = tmp_path / "stiff.toml"
    line.write_text("[line]\nk2_N_m = 1.1e6\n")
    assert main(["actuator", "--line", str(line), "--out", str(tmp_path / "o")]) == 0
    text = capsys.readouterr().out
    assert "bandwidth, blocked" in text and "25.4 Hz" in text and "Plots:" in text
    blocked = float(text.split("bandwidth, blocked")[1].split("Hz")[0])
    assert blocked > 1.3 * json.loads(json_run[1])["bandwidth_Hz"]["blocked"]


def test_missing_load_key_is_exit_2(tmp_path, capsys):
    line = tmp_path / "load.toml"
    line.write_text("[test_load]\nm3_kg = 1.0\nb3_Ns_m = 20.0\n")
    assert main(["actuator", "--line", str(line), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "test_load.k3_N_m" in err and err.count("\n") == 1


def test_non_positive_mass_is_exit_2(tmp_path, capsys):
    line = tmp_path / "line.toml"
    line.write_text("[line]\nm2_kg = 0.0\n")
    assert main(["actuator", "--line", str(line), "--out", str(tmp_path / "o")]) == 2
    assert "line.m2_kg" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_a_line_file_that_is_not_a_regular_file_is_refused_at_once(tmp_path, capsys, kind):
    import os

    path = {"fifo": tmp_path / "line.toml", "device": "/dev/zero", "folder": tmp_path}[kind]
    if kind == "fifo":
        os.mkfifo(path)  # reading it would wait for a writer forever
    assert main(["actuator", "--line", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}: is " in err and "line file" in err


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[test_load]\nm3_kg = 1.87\nk3_N_m = 0.0\nb3_Ns_m = 20.0\n", "no static force per command"),  # a damper alone
        ("[line]\nk1_N_m = 1.0\n", "line.k1_N_m: value 1 is outside the allowed range [100, 1e+09]"),
        ("[test_load]\nm3_kg = 1e-9\nk3_N_m = 1e12\nb3_Ns_m = 20.0\n", "test_load.m3_kg: value 1e-09 is outside"),
        ("[line]\nk2_N_m = { value = 5.5e5, unit = 'N/mm' }\n", "line.k2_N_m.unit: unknown key"),
    ],
)
def test_a_line_without_a_bandwidth_is_one_line_naming_the_file(tmp_path, capsys, text, words):
    line = tmp_path / "line.toml"
    line.write_text(text)
    assert main(["actuator", "--line", str(line), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"srl-plan actuator: error: {line}: ") and words in err


def test_a_bad_out_folder_fails_before_the_work(tmp_path, capsys, monkeypatch):
    import srl_planner.commands.actuator as actuator

    def no_work(*args, **kwargs):
        raise AssertionError("the report was computed before --out was checked")

    monkeypatch.setattr(actuator, "actuator_report", no_work)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main(["actuator", "--out", str(blocker / "plots")]) == 2
    assert "cannot create the directory (Not a directory)" in capsys.readouterr().err


def test_plots_replace_a_symlink_in_the_out_folder_never_write_through_it(json_run):
    _, _, out, _ = json_run
    assert _victim(out).read_text() == "kept"
    pareto = out / "actuator_pareto.png"
    assert pareto.is_file() and not pareto.is_symlink()
    assert (out / "plan.json").read_text() == "another command's"  # the folder's other files stay
    assert sorted(p.name for p in out.iterdir()) == sorted(["plan.json", *PLOT_NAMES])  # no temporary left


def test_a_valid_line_at_the_edge_of_its_ranges_is_reported_and_plotted(tmp_path, capsys):
    line = tmp_path / "damped.toml"
    line.write_text("[line]\nb1_Ns_m = 1e5\nk1_N_m = 100.0\n")  # allowed; it never rises to 90 % in the step
    assert main(["actuator", "--line", str(line), "--out", str(tmp_path / "o"), "--json"]) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert 0.0 < report["bandwidth_Hz"]["compliant"] < 1e-2  # the -3 dB search starts below its usual 0.01 Hz
    assert report["rise_time_s"]["open_loop"] is None
    assert captured.err == ""  # the tuner's simplex meets unstable gains (inf - inf): no warning shown
    assert all((tmp_path / "o" / name).is_file() for name in PLOT_NAMES)


def test_the_table_shows_a_figure_the_model_cannot_give_as_n_a(json_run):
    """A line whose loop never crosses 0 dB has no phase margin (null in the JSON): the table says n/a for it
    (seen at controller_rate_Hz = 20 kHz, and a load with no crossing), never a TypeError."""
    import copy

    from srl_planner.commands.actuator import _table

    report = copy.deepcopy(json.loads(json_run[1]))
    for loop in ("force_pi", "pressure_pi"):
        for key in ("phase_margin_deg", "crossover_Hz", "closed_loop_bandwidth_Hz", "gain_margin_dB"):
            report["tuned_pi"][loop][key] = None
    report["bandwidth_detail"]["blocked"]["minus_3dB_Hz"] = None
    report["rise_time_s"]["open_loop"] = None
    text = _table(report, [])
    assert "PM n/a deg at n/a Hz, closed-loop -3 dB n/a Hz" in text and "(-3 dB at n/a Hz)" in text
