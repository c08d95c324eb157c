"""Parameter files: provenance, derived values and validation."""

import math
import re

import pytest

from srl_planner import ParameterError, SrlParams, load_params
from srl_planner.core.resources import robots_dir

DEFAULT = robots_dir() / "srl_2dof.toml"


def test_every_value_has_provenance():
    p = SrlParams.default()
    text = DEFAULT.read_text()
    keys = re.findall(r"^(\w+) = \{", text, flags=re.M)
    assert len(keys) == len(p.provenance) > 30
    assert {v.source for v in p.provenance.values()} <= {"paper", "derived", "assumption"}
    assert p.provenance["limits.shoulder_torque_Nm"].source == "paper"
    assert p.provenance["arm.link1_length_m"].source == "assumption"


def test_derived_pulley_radii_and_working_pressure():
    p = SrlParams.default()
    r_sh, r_el = p.joint_pulley_radius_m
    assert r_sh == pytest.approx(0.044 / math.radians(115), rel=1e-12)
    assert r_sh == pytest.approx(21.9e-3, abs=0.05e-3)
    assert r_el == pytest.approx(14.0e-3, abs=0.05e-3)
    # Both joints sit at the same working pressure, ~85 % of the diaphragm rating (DESIGN.md §4).
    for pressure in p.working_pressure_Pa:
        assert pressure == pytest.approx(2.65e6, rel=0.01)
        assert pressure / p.hydraulics.pressure_rating_Pa == pytest.approx(0.855, abs=0.01)


def write_variant(tmp_path, old, new):
    text = DEFAULT.read_text()
    assert old in text
    path = tmp_path / "variant.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("link1_mass_kg = { value = 1.1", "link1_mass_kg = { value = -1.1", r"link1_mass_kg.*-1\.1.*\[0\.01, 50\]"),
        ("k2_N_m = { value = 2.76e5", "k2_N_m = { value = 0.0", r"line\.k2_N_m.*0.*\[100, 1e\+09\]"),
        ("slave_area_m2 = { value = 671e-6", "slave_area_m2 = { value = 1e-300", r"slave_area_m2.*\[1e-06, 0\.01\]"),
        ("controller_rate_Hz = { value = 1500.0", "controller_rate_Hz = { value = 1e6", r"rate_Hz.*\[10, 20000\]"),
        ("k1_N_m = { value = 2.76e5", "k1_N_m = { value = 1.0", r"line\.k1_N_m.*\[100, 1e\+09\]"),
        ("link1_length_m = { value = 0.45", "link1_length_m = { value = nan", r"arm\.link1_length_m.*not finite"),
        ("m1_kg = { value = 1.0", 'm1_kg = { value = "heavy"', r"line\.m1_kg.*expected a number"),
        ("min_pressure_Pa = { value = 50e3", "min_pressure_Pa = { value = 5e6", r"min_pressure_Pa.*pressure_rating"),
        ("total_mass_kg = { value = 2.7", "total_mass_kg = { value = 3.0", r"arm\.total_mass_kg"),
        ("shoulder_lower_deg = { value = -70.0", "shoulder_lower_deg = { value = 50.0", r"shoulder_lower_deg"),
        ('source = "paper" }', 'source = "folklore" }', r"source 'folklore'"),
        ("[test_load]", '[test_load]\nextra_kg = { value = 1.0, source = "paper" }', r"test_load\.extra_kg.*unknown"),
        ("m3_kg = { value = 1.87", "m3_kg = { unit = 'g', value = 1.87", r"test_load\.m3_kg\.unit: unknown key"),
    ],
)
def test_non_physical_parameter_is_a_clear_error(tmp_path, old, new, match):
    path = write_variant(tmp_path, old, new)
    with pytest.raises(ParameterError, match=match) as info:
        load_params(path)
    assert str(path) in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_key_and_bad_toml(tmp_path):
    path = write_variant(tmp_path, 'b3_Ns_m = { value = 20.0, source = "paper" }', "")
    with pytest.raises(ParameterError, match=r"test_load\.b3_Ns_m: missing key"):
        load_params(path)
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe[arm")
    with pytest.raises(ParameterError, match="is UTF-16 text .* save the parameter file as UTF-8"):
        load_params(bad)
    bad.write_bytes(b"[arm\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_params(bad)
    with pytest.raises(ParameterError, match="file not found"):
        load_params(tmp_path / "nope.toml")


def test_overrides_are_validated():
    p = SrlParams.default()
    assert p.with_overrides({"hydraulics.pressure_rating_Pa": 4e6}).hydraulics.pressure_rating_Pa == 4e6
    assert p.hydraulics.pressure_rating_Pa == 3.1e6
    with pytest.raises(ParameterError, match="arm.link1_length_m"):
        p.with_overrides({"arm.link1_length_m": -0.1})
    with pytest.raises(ParameterError, match="unknown parameter"):
        p.with_overrides({"arm.wingspan_m": 1.0})


def test_a_parameter_file_that_is_a_fifo_is_refused_not_read(tmp_path):
    import os

    from srl_planner.core.params import load_params

    fifo = tmp_path / "params.toml"
    os.mkfifo(fifo)  # no writer: reading it would wait forever
    with pytest.raises(ParameterError, match="is a FIFO") as info:
        load_params(fifo)
    assert info.value.file == str(fifo)
