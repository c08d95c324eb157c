"""``srl-plan actuator``: JSON keys, table, plots, ``--line`` overrides and bad input."""

from __future__ import annotations

import json

import pytest

from srl_planner.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def json_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("act")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["actuator", "--out", str(out), "--json"])
    return code, buf.getvalue(), out


def test_json_has_the_issue_keys(json_run):
    code, text, _ = json_run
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
    _, text, out = json_run
    plots = json.loads(text)["plots"]
    assert len(plots) == 4  # line Bode, tracking, loop Bode with margins, Pareto front
    for p in plots:
        with open(p, "rb") as fh:
            assert fh.read(8) == PNG_MAGIC
        assert str(out) in p


def test_table_with_stiffer_hose(tmp_path, capsys, json_run):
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
