"""A corpus of hostile task files: every one exits 2 with one line naming the file, never a traceback.

The corpus is generated into a temporary folder (nesting, encodings, sizes, types, ranges,
phase orders, keys, paths) plus the hand-made files of ``tests/hostile/``. The bulk runs
through the command's ``main()`` in-process; a handful run as real processes. Every file
is refused while it is read or validated, so no file reaches the planner.
"""

import contextlib
import copy
import io
import math
import os
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
from test_cli_invalid import BASE, dump

from srl_planner.cli import main
from srl_planner.core.errors import TaskError
from srl_planner.task_bounds import MAX_INTERVALS
from srl_planner.tasks import load_task

HAND_MADE = Path(__file__).parent / "hostile"


def _refused(content: bytes) -> bool:
    """Whether the task reader refuses ``content`` (a generated case the schema accepts is not hostile)."""
    from srl_planner.tasks import parse_task

    try:
        parse_task(tomllib.loads(content.decode()))
    except (TaskError, tomllib.TOMLDecodeError):
        return True
    return False


def _doc(mutate=None) -> dict:
    doc = copy.deepcopy(BASE)
    if mutate is not None:
        mutate(doc)
    return doc


def _set(path, value):
    def mutate(doc):
        node = doc
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value

    return mutate


def _delete(path):
    def mutate(doc):
        node = doc
        for p in path[:-1]:
            node = node[p]
        del node[path[-1]]

    return mutate


def _phases(*phases):
    return _set(("phase",), [dict(p) for p in phases])


REACH = {"kind": "reach", "duration_s": 1.0}
PRESS = {"kind": "press", "duration_s": 0.3, "force_N": 23.0}
HOLD = {"kind": "hold", "duration_s": 2.0, "force_N": 23.0}
STROKE = {"kind": "stroke", "duration_s": 1.0, "force_N": 23.0, "to_height_m": 1.3}
RELEASE = {"kind": "release", "duration_s": 1.0}

NUMERIC_KEYS = {
    ("wearer", "wall_distance_m"): (0.05, 3.0),
    ("wearer", "sway_amplitude_m"): (0.0, 0.1),
    ("wearer", "sway_frequency_Hz"): (0.0, 5.0),
    ("contact", "height_m"): (0.0, 2.5),
    ("contact", "friction"): (0.0, 2.0),
    ("contact", "panel_mass_kg"): (0.0, 50.0),
    ("phase", 0, "duration_s"): (0.01, 60.0),
    ("phase", 1, "duration_s"): (0.01, 60.0),
    ("phase", 1, "force_N"): (0.0, 500.0),
    ("phase", 2, "duration_s"): (0.01, 60.0),
}
ALL_KEYS = [
    ("name",),
    ("description",),
    ("controller",),
    ("wearer",),
    ("contact",),
    ("phase",),
    ("expect",),
    ("wearer", "motion"),
    ("wearer", "drilling"),
    ("phase", 0, "kind"),
    ("phase", 3, "kind"),
    ("expect", "feasible"),
    *NUMERIC_KEYS,
]
WRONG_VALUES = {
    "string": "x",
    "bool": True,
    "array": [1, 2],
    "table": {"a": 1},
    "empty_array": [],
    "datetime": "1979-05-27T07:32:00Z",  # written bare (a TOML datetime), see _value_text
}


def _value_text(kind, value):
    return "1979-05-27T07:32:00Z" if kind == "datetime" else None


def _dump_with(doc, raw_values: dict) -> bytes:
    """``dump(doc)`` with the values of ``raw_values`` ({placeholder: TOML text}) written verbatim."""
    text = dump(doc)
    for placeholder, toml_text in raw_values.items():
        text = text.replace(f'"{placeholder}"', toml_text)
    return text.encode()


def _generated() -> dict[str, bytes]:
    """name -> file content; every document is invalid."""
    files: dict[str, bytes] = {}
    base = dump(BASE)
    base_no_expect = dump({k: v for k, v in BASE.items() if k != "expect"})

    # -- nesting: arrays and inline tables nested past the bound (and far past it) ------------------
    for depth in (9, 12, 20, 50, 100, 500, 5000):
        files[f"nest_array_{depth}"] = ("x = " + "[" * depth + "]" * depth + "\n").encode()
        files[f"nest_table_{depth}"] = ("x = " + "{a = " * depth + "1" + "}" * depth + "\n").encode()
        files[f"nest_mixed_{depth}"] = ("x = " + "[{a = " * depth + "1" + "}]" * depth + "\n").encode()
        files[f"nest_in_task_{depth}"] = base.replace(
            "[wearer]", "notes = " + "[" * depth + "1" + "]" * depth + "\n[wearer]"
        ).encode()
        files[f"nest_unclosed_{depth}"] = ("x = " + "[" * depth + "\n").encode()
    for depth in (2, 5, 8):  # within the bound: parsed, then refused as an unknown key
        files[f"nest_shallow_{depth}"] = base.replace(
            "[wearer]", "notes = " + "[" * depth + "]" * depth + "\n[wearer]"
        ).encode()
    files["nest_in_string"] = base.replace("[wearer]", 'notes = "' + "[" * 600 + '"\n[wearer]').encode()
    files["nest_dotted_keys_300"] = ("x" + ".x" * 300 + " = 1\n").encode()
    files["nest_table_headers_300"] = ("[" + ".".join(["t"] * 300) + "]\nv = 1\n").encode()

    # -- encodings -------------------------------------------------------------------------------
    bad = dump(_doc(_delete(("contact", "friction"))))
    latin = base.replace("drills", "perce les trous du café")
    for enc in ("utf-16", "utf-16-le", "utf-16-be", "utf-32", "utf-32-le", "utf-32-be"):
        files[f"enc_{enc}"] = base.encode(enc)
        files[f"enc_{enc}_bad"] = bad.encode(enc)
    files["enc_utf16_bom_le"] = b"\xff\xfe" + base.encode("utf-16-le")
    files["enc_utf16_bom_be"] = b"\xfe\xff" + base.encode("utf-16-be")
    files["enc_latin1"] = latin.encode("latin-1")
    files["enc_cp1252"] = base.replace("drills", "drills \u2013 fast").encode("cp1252")
    files["enc_bom_then_bad"] = b"\xef\xbb\xbf" + bad.encode()
    files["enc_double_bom"] = b"\xef\xbb\xbf\xef\xbb\xbf" + base.encode()
    files["enc_bom_only"] = b"\xef\xbb\xbf"
    files["enc_empty"] = b""
    files["enc_whitespace"] = b"   \n\t\n"
    files["enc_crlf_bad"] = bad.replace("\n", "\r\n").encode()
    files["enc_cr_only"] = base.replace("\n", "\r").encode()
    for offset in (0, 1, 10, 100, len(base) // 2, len(base) - 1):
        raw = base.encode()
        files[f"enc_nul_at_{offset}"] = raw[:offset] + b"\x00" + raw[offset:]
    files["enc_nul_in_string"] = base.replace("drills", "dri\x00lls").encode()
    files["enc_escape_nul"] = base.replace("drills", "dri\\u0000lls").encode()  # valid TOML; the name is bad below
    files["enc_escape_nul"] = files["enc_escape_nul"].replace(b'"panel_hold_drilling"', b'"bad\\u0000name"')
    files["enc_surrogate_escape"] = base.replace("drills", "\\ud800").encode()
    files["enc_overlong_utf8"] = base.encode().replace(b"drills", b"\xc0\xafdrills")
    files["enc_truncated_utf8"] = base.encode().replace(b"drills", b"\xe2\x82")
    files["enc_lone_continuation"] = base.encode().replace(b"drills", b"\x80\x80")
    files["enc_png"] = b"\x89PNG\r\n\x1a\n" + bytes(range(256))
    files["enc_gzip"] = b"\x1f\x8b\x08\x00" + bytes(64)
    files["enc_elf"] = b"\x7fELF" + bytes(60)
    for seed in range(12):
        rng = __import__("random").Random(seed)
        files[f"enc_random_{seed}"] = bytes(rng.randrange(256) for _ in range(64 + 32 * seed))
    files["enc_control_chars"] = base.replace("drills", "dri\x07\x1blls").encode()

    # -- sizes -------------------------------------------------------------------------------------
    files["size_over_cap"] = (base + "# " + "x" * (1 << 20) + "\n").encode()
    files["size_description_3000"] = dump(_doc(_set(("description",), "d" * 3000))).encode()
    files["size_description_500k"] = dump(_doc(_set(("description",), "d" * 500_000))).encode()
    files["size_name_65"] = dump(_doc(_set(("name",), "n" * 65))).encode()
    files["size_name_500k"] = dump(_doc(_set(("name",), "n" * 500_000))).encode()
    files["size_kind_500k"] = dump(_doc(_set(("phase", 0, "kind"), "k" * 500_000))).encode()
    files["size_key_100k"] = base.replace("[wearer]", "k" * 100_000 + " = 1\n[wearer]").encode()
    files["size_21_phases"] = dump(_doc(_phases(REACH, PRESS, *[HOLD] * 19))).encode()
    files["size_10000_phases"] = dump(_doc(_phases(REACH, PRESS, *[HOLD] * 9998))).encode()
    files["size_grid_20x60s"] = dump(_doc(_phases(REACH, PRESS, *[dict(HOLD, duration_s=60.0)] * 17, RELEASE))).encode()
    files["size_grid_one_long_hold"] = dump(_doc(_phases(REACH, PRESS, dict(HOLD, duration_s=60.0), RELEASE))).encode()
    files["size_grid_long_reach"] = dump(_doc(_phases(dict(REACH, duration_s=60.0), PRESS))).encode()
    files["size_many_limits"] = dump(
        _doc(_set(("expect",), {"feasible": False, "limits": ["joint_torque"] * 10_000 + ["nope"]}))
    ).encode()
    files["size_int_5000_digits"] = base.replace("duration_s = 1.0", "duration_s = " + "9" * 5000, 1).encode()
    files["size_int_400_digits"] = base.replace("duration_s = 1.0", "duration_s = " + "9" * 400, 1).encode()
    files["size_float_1e400"] = base.replace("duration_s = 1.0", "duration_s = 1e400", 1).encode()
    files["size_no_phases"] = dump(_doc(_set(("phase",), []))).encode()
    files["size_one_phase"] = dump(_doc(_phases(REACH))).encode()

    # -- types: every key given a value of the wrong type -----------------------------------------
    for path in ALL_KEYS:
        for kind, value in WRONG_VALUES.items():
            label = "_".join(str(p) for p in path)
            if kind == "datetime":
                doc = _doc(_set(path, "@@DATETIME@@"))
                content = _dump_with(doc, {"@@DATETIME@@": "1979-05-27T07:32:00Z"})
            else:
                doc = _doc(_set(path, value))
                content = dump(doc).encode()
            if _refused(content):
                files[f"type_{label}_{kind}"] = content
            # a value the schema accepts (e.g. a string description) is not hostile: left out
    for value in ("1", "{}", '"joint_torque"', "[[]]"):
        files[f"type_expect_limits_{value}"] = (
            base_no_expect + f"[expect]\nfeasible = false\nlimits = {value}\n"
        ).encode()
    files["type_limits_ints"] = (base_no_expect + "[expect]\nfeasible = false\nlimits = [1, 2]\n").encode()
    files["type_limits_mixed"] = (
        base_no_expect + '[expect]\nfeasible = false\nlimits = ["joint_torque", 3]\n'
    ).encode()
    files["type_phase_table_not_array"] = base.replace("[[phase]]", "[phase]", 1).encode()
    files["type_phase_scalars"] = dump(_doc(_set(("phase",), [1, 2, 3]))).encode()

    # -- ranges: below, above, at an open bound, non-finite, huge --------------------------------
    for path, (lo, hi) in NUMERIC_KEYS.items():
        label = "_".join(str(p) for p in path)
        candidates = {
            "below": lo - 1.0,
            "tiny_below": lo - 1e-9 if lo != 0.0 else -1e-9,
            "above": hi + 1.0,
            "far_above": 1e308,
            "far_below": -1e308,
            "nan": math.nan,
            "inf": math.inf,
            "minus_inf": -math.inf,
            "huge_int": 10**30,
            "negative_int": -5,
        }
        for kind, value in candidates.items():
            doc = _doc(_set(path, value))
            content = dump(doc).encode()
            if _refused(content):
                files[f"range_{label}_{kind}"] = content
    files["range_wall_inside_mount"] = dump(_doc(_set(("wearer", "wall_distance_m"), 0.06))).encode()
    files["range_wall_at_mount"] = dump(_doc(_set(("wearer", "wall_distance_m"), 0.12))).encode()
    files["range_stroke_height_zero"] = dump(
        _doc(_phases(REACH, PRESS, dict(STROKE, to_height_m=0.0), RELEASE))
    ).encode()
    files["range_stroke_height_high"] = dump(
        _doc(_phases(REACH, PRESS, dict(STROKE, to_height_m=9.0), RELEASE))
    ).encode()
    files["range_press_zero_force"] = dump(_doc(_phases(REACH, dict(PRESS, force_N=0.0)))).encode()
    files["range_vertical_sway"] = dump(_doc(_set(("wearer", "sway_vertical_amplitude_m"), 0.5))).encode()

    # -- orders of the phases --------------------------------------------------------------------
    orders = {
        "hold_first": (HOLD, PRESS),
        "press_first": (PRESS, HOLD),
        "release_first": (RELEASE, REACH),
        "stroke_first": (STROKE,),
        "reach_twice": (REACH, REACH, PRESS),
        "reach_after_press": (REACH, PRESS, REACH),
        "press_twice": (REACH, PRESS, PRESS),
        "press_after_hold": (REACH, PRESS, HOLD, PRESS),
        "hold_without_press": (REACH, HOLD),
        "stroke_without_press": (REACH, STROKE),
        "release_without_press": (REACH, RELEASE),
        "after_release": (REACH, PRESS, RELEASE, HOLD),
        "release_twice": (REACH, PRESS, RELEASE, RELEASE),
        "reach_only": (REACH,),
        "hold_force_mismatch": (REACH, PRESS, dict(HOLD, force_N=30.0)),
        "stroke_force_mismatch": (REACH, PRESS, dict(STROKE, force_N=10.0)),
        "stroke_no_height": (REACH, PRESS, {k: v for k, v in STROKE.items() if k != "to_height_m"}),
        "hold_with_height": (REACH, PRESS, dict(HOLD, to_height_m=1.0)),
        "reach_with_force": (dict(REACH, force_N=3.0), PRESS),
        "release_with_force": (REACH, PRESS, dict(RELEASE, force_N=3.0)),
        "press_no_force": (REACH, {k: v for k, v in PRESS.items() if k != "force_N"}),
        "no_kind": (REACH, {k: v for k, v in PRESS.items() if k != "kind"}),
        "no_duration": ({"kind": "reach"}, PRESS),
        "unknown_kind": (REACH, dict(PRESS, kind="push")),
        "kind_capitalised": (dict(REACH, kind="Reach"), PRESS),
    }
    for label, phases in orders.items():
        files[f"order_{label}"] = dump(_doc(_phases(*phases))).encode()
    files["order_panel_with_stroke"] = dump(
        _doc(lambda d: (d["contact"].update(panel_mass_kg=1.0), _phases(REACH, PRESS, STROKE)(d)))
    ).encode()
    files["order_still_with_sway_keys"] = dump(_doc(_set(("wearer", "motion"), "still"))).encode()
    files["order_feasible_with_limits"] = dump(
        _doc(_set(("expect",), {"feasible": True, "limits": ["joint_torque"]}))
    ).encode()
    files["order_expect_no_feasible"] = dump(_doc(_set(("expect",), {"limits": []}))).encode()

    # -- keys: missing, misspelt, unknown, odd ----------------------------------------------------
    for path in [
        ("name",),
        ("wearer",),
        ("contact",),
        ("phase",),
        ("wearer", "wall_distance_m"),
        ("wearer", "motion"),
        ("contact", "height_m"),
        ("contact", "friction"),
        ("wearer", "sway_amplitude_m"),
        ("wearer", "sway_frequency_Hz"),
    ]:
        files["missing_" + "_".join(map(str, path))] = dump(_doc(_delete(path))).encode()
    misspellings = {
        ("contact", "friction"): "frictoin",
        ("contact", "height_m"): "hieght_m",
        ("wearer", "wall_distance_m"): "wall_distnace_m",
        ("wearer", "motion"): "moton",
        ("wearer", "sway_frequency_Hz"): "sway_frequency_hz",
        ("phase", 0, "duration_s"): "duraton_s",
        ("phase", 0, "kind"): "knid",
        ("phase", 1, "force_N"): "force_n",
        ("name",): "nmae",
    }
    for path, wrong in misspellings.items():

        def rename(doc, path=path, wrong=wrong):
            node = doc
            for p in path[:-1]:
                node = node[p]
            node[wrong] = node.pop(path[-1])

        files[f"misspelt_{wrong}"] = dump(_doc(rename)).encode()
    files["misspelt_feasable"] = (base_no_expect + "[expect]\nfeasable = true\n").encode()
    files["misspelt_limit_name"] = (base_no_expect + '[expect]\nfeasible = false\nlimits = ["joint_torqe"]\n').encode()
    files["misspelt_table_contcat"] = base.replace("[contact]", "[contcat]").encode()
    files["misspelt_table_phases"] = base.replace("[[phase]]", "[[phases]]").encode()
    files["misspelt_controller"] = dump(_doc(_set(("controller",), "force_p"))).encode()
    files["misspelt_motion_value"] = dump(_doc(_set(("wearer", "motion"), "sawy"))).encode()
    files["unknown_key_top"] = ("zzz_unknown = 1\n" + base).encode()
    for table in ("wearer", "contact", "expect"):
        files[f"unknown_key_{table}"] = base.replace(f"[{table}]\n", f"[{table}]\nzzz_unknown = 1\n").encode()
    files["unknown_key_phase"] = base.replace('kind = "reach"', 'kind = "reach"\ncolour = "red"').encode()
    files["key_with_newline"] = ('"bad\\nkey" = 1\n' + base).encode()
    files["key_with_tab_and_escape"] = ('"bad\\t\\u001bkey" = 1\n' + base).encode()
    files["key_empty"] = ('"" = 1\n' + base).encode()
    files["key_unicode"] = ("ключ = 1\n" + base).encode()
    files["key_duplicate"] = base.replace('name = "panel_hold_drilling"', 'name = "a"\nname = "b"').encode()
    files["key_redefined_table"] = (base + "[wearer]\nmotion = 'still'\n").encode()
    files["name_uppercase"] = dump(_doc(_set(("name",), "Panel Hold"))).encode()
    files["name_empty"] = dump(_doc(_set(("name",), ""))).encode()
    files["name_newline"] = dump(_doc(_set(("name",), "a\nb"))).encode()
    files["name_unicode"] = dump(_doc(_set(("name",), "pänel"))).encode()

    # -- TOML syntax -----------------------------------------------------------------------------
    syntax = {
        "syntax_unclosed_string": 'name = "abc\n',
        "syntax_unclosed_table": "[wearer\n",
        "syntax_equals_missing": 'name "x"\n',
        "syntax_bare_value": "just words\n",
        "syntax_json": '{"name": "x"}\n',
        "syntax_yaml": "name: x\nwearer:\n  motion: still\n",
        "syntax_trailing_comma": "x = [1, 2,,]\n",
        "syntax_multiline_unclosed": 'x = """abc\n',
        "syntax_bad_escape": 'x = "\\q"\n',
        "syntax_bad_number": "x = 1.2.3\n",
        "syntax_leading_zero": "x = 012\n",
        "syntax_bad_date": "x = 2026-13-45\n",
        "syntax_html": "<html><body>task</body></html>\n",
    }
    for label, text in syntax.items():
        files[label] = text.encode()
    return files


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> list[Path]:
    folder = tmp_path_factory.mktemp("hostile")
    paths = []
    for name, content in _generated().items():
        path = folder / f"{name}.toml"
        path.write_bytes(content)
        paths.append(path)
    # -- paths that are not regular files, or not there -------------------------------------------
    fifo = folder / "path_fifo.toml"
    os.mkfifo(fifo)
    (folder / "path_folder.toml").mkdir()
    loop_a, loop_b = folder / "path_loop_a.toml", folder / "path_loop_b.toml"
    loop_a.symlink_to(loop_b)
    loop_b.symlink_to(loop_a)
    (folder / "path_dangling.toml").symlink_to(folder / "nowhere.toml")
    (folder / "path_link_to_dev_zero.toml").symlink_to("/dev/zero")
    (folder / "path_link_to_folder.toml").symlink_to(folder / "path_folder.toml")
    sock_path = folder / "path_socket.toml"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.bind(str(sock_path))
    weird = folder / "path_new\nline.toml"
    weird.write_bytes(b"\xff")
    paths += [fifo, folder / "path_folder.toml", loop_a, loop_b, folder / "path_dangling.toml"]
    paths += [folder / "path_link_to_dev_zero.toml", folder / "path_link_to_folder.toml", sock_path, weird]
    paths += [Path("/dev/zero"), Path("/dev/null"), Path("/dev/urandom"), folder / "missing.toml"]
    paths += [folder / ("n" * 300 + ".toml"), folder / "missing_dir" / "x.toml", Path("/proc/self/status")]
    paths += sorted(HAND_MADE.glob("*.toml"))
    yield paths
    sock.close()


def run_cli(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def _shown(path: Path) -> str:
    """The path as a one-line message shows it (control characters escaped)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(path))


def test_corpus_is_large_and_varied(corpus):
    assert len(corpus) >= 300
    families = {p.name.split("_")[0] for p in corpus}
    assert {"nest", "enc", "size", "type", "range", "order", "misspelt", "path", "syntax"} <= families


@pytest.fixture
def no_planning(monkeypatch):
    """Building the pipeline fails the test: a hostile file must be refused before any planning."""
    import srl_planner.pipeline

    def refuse(self, *args, **kwargs):
        raise AssertionError("a hostile file reached the planner")

    monkeypatch.setattr(srl_planner.pipeline.Pipeline, "__init__", refuse)


def test_every_hostile_file_exits_2_with_one_line(corpus, no_planning):
    failures = []
    start = time.perf_counter()
    for path in corpus:
        rc, out, err = run_cli(["plan", str(path)])
        lines = err.strip().splitlines()
        ok = rc == 2 and len(lines) == 1 and "Traceback" not in err and _shown(path) in lines[0] and out == ""
        if not ok:
            failures.append(f"{path.name!r}: rc={rc} stderr={err[:300]!r}")
    assert not failures, "\n".join(failures)
    assert time.perf_counter() - start < 30.0  # refused while read or validated, never planned


@pytest.mark.parametrize("command", ["view", "optimise"])
def test_other_commands_refuse_the_same_files(corpus, command, no_planning):
    sample = [p for p in corpus if p.name.startswith(("nest_array_500", "enc_utf-16", "path_fifo", "misspelt_"))]
    assert len(sample) >= 5
    for path in sample:
        rc, _, err = run_cli([command, str(path)])
        assert rc == 2 and len(err.strip().splitlines()) == 1 and _shown(path) in err, (path.name, err)


def test_check_reports_every_bad_file_and_goes_on(corpus, no_planning):
    folder = corpus[0].parent
    rc, out, err = run_cli(["check", "--quiet", str(folder)])
    assert rc == 2
    assert "Traceback" not in out + err
    n_toml = len([p for p in folder.glob("*.toml")])
    assert out.count("INVALID") == n_toml
    assert "0/" in out.splitlines()[-1]


def test_messages_speak_the_task_language(corpus):
    by_name = {p.name: p for p in corpus}

    def message(name):
        return run_cli(["plan", str(by_name[name])])[2]

    assert "contact.frictoin: unknown key; did you mean 'friction'?" in message("misspelt_frictoin.toml")
    assert "wearer.wall_distnace_m: unknown key; did you mean 'wall_distance_m'?" in message(
        "misspelt_wall_distnace_m.toml"
    )
    assert "contcat: unknown key; did you mean 'contact'?" in message("misspelt_table_contcat.toml")
    assert "did you mean 'joint_torque'?" in message("misspelt_limit_name.toml")
    assert "did you mean 'force_pi'?" in message("misspelt_controller.toml")
    wall = message("range_wall_inside_mount.toml")
    assert "wearer.wall_distance_m: value 0.06 is outside the allowed range (0.121, 3] m" in wall
    assert "wall_forward_m" not in wall
    assert "phase[2].duration_s: value -0.99 is outside the allowed range [0.01, 60] s" in message(
        "range_phase_2_duration_s_below.toml"
    )
    assert "nested deeper than 8 levels" in message("nest_array_500.toml")
    assert "is UTF-16 text" in message("enc_utf16_bom_le.toml")
    assert "Latin-1" in message("enc_latin1.toml")
    assert "is a FIFO" in message("path_fifo.toml")
    assert "is a folder" in message("path_folder.toml")
    assert "more than 1048576 bytes" in message("size_over_cap.toml") or "bytes; a task file may be" in message(
        "size_over_cap.toml"
    )
    assert "description: 3000 characters; at most 2000 allowed" in message("size_description_3000.toml")
    assert "no phase may follow 'release'" in message("order_after_release.toml")
    assert "'press' is allowed only right after 'reach'" in message("order_press_after_hold.toml")
    assert "keeps the contact force" in message("order_hold_force_mismatch.toml")
    assert "task needs" in message("size_grid_20x60s.toml")
    assert len(message("size_name_500k.toml")) < 400  # the value is shown shortened, not echoed
    assert "\\n" in message("key_with_newline.toml")  # one line: the newline is shown escaped


def test_oversize_task_refused_in_under_a_second(corpus, no_planning):
    path = next(p for p in corpus if p.name == "size_grid_20x60s.toml")
    start = time.perf_counter()
    rc, _, err = run_cli(["plan", str(path)])
    elapsed = time.perf_counter() - start
    assert rc == 2 and elapsed < 1.0, (elapsed, err)
    from srl_planner.task_bounds import task_intervals

    task = load_task(path)
    n = task_intervals(task)
    assert n == 100 + 30 + 17 * 6000 + 100  # reach 1 s, press 0.3 s, 17 holds of 60 s, release 1 s
    assert f"task needs {n} intervals (1022.3 s at 100 knots per second); at most {MAX_INTERVALS}" in err
    assert "shorten the phases or lower knots_per_second" in err
    rc, _, err = run_cli(["plan", str(path), "--knots-per-second", "1"])  # coarser, still too large
    assert rc == 2 and f"task needs {task_intervals(task, 1.0)} intervals" in err


def test_task_intervals_counts_as_the_planner(corpus):
    from srl_planner.planning.config import intervals_for
    from srl_planner.planning.problem import Phase, PhaseKind
    from srl_planner.task_bounds import task_intervals

    task = load_task(next(p for p in corpus if p.name == "size_grid_20x60s.toml"))
    for kps in (1.0, 7.3, 100.0, 333.0):
        phases = [Phase(PhaseKind(p.kind.value), p.duration_s, p.force_N) for p in task.phases]
        assert task_intervals(task, kps) == sum(intervals_for(ph, kps) for ph in phases)


def test_bom_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + dump(BASE).encode())
    assert load_task(path).name == "panel_hold_drilling"
    crlf = tmp_path / "crlf.toml"
    crlf.write_bytes(b"\xef\xbb\xbf" + dump(BASE).replace("\n", "\r\n").encode())
    assert load_task(crlf).name == "panel_hold_drilling"


def test_expect_is_optional(tmp_path):
    doc = copy.deepcopy(BASE)
    del doc["expect"]
    path = tmp_path / "new_task.toml"
    path.write_text(dump(doc))
    assert load_task(path).expect is None


def test_fifo_and_dev_zero_in_real_processes(tmp_path):
    """A FIFO with no writer and an endless device are refused at once, not read (two real processes)."""
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    (tmp_path / "zero.toml").symlink_to("/dev/zero")
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 500 + "]" * 500 + "\n")
    (tmp_path / "utf16.toml").write_bytes(dump(BASE).encode("utf-16"))
    exe = Path(sys.executable).with_name("srl-plan")
    res = subprocess.run([str(exe), "plan", str(fifo)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and res.stdout == "", res.stderr
    assert res.stderr.strip().splitlines() == [
        f"srl-plan plan: error: {fifo}: is a FIFO (named pipe), not a task file; only regular files are read"
    ]
    res = subprocess.run([str(exe), "check", "--quiet", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert res.stdout.count("INVALID") == 4
    for fragment in ("is a FIFO", "is a device", "nested deeper than 8 levels", "is UTF-16 text"):
        assert fragment in res.stdout


def test_params_and_out_paths_are_refused_before_planning(tmp_path, no_planning):
    task = tmp_path / "t.toml"
    task.write_text(dump(BASE))
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    cases = [
        (["--params", str(tmp_path)], "is a folder, not a parameter file"),
        (["--params", "/dev/zero"], "is a device"),
        (["--params", str(tmp_path / "nope.toml")], "file not found"),
        (["--out", str(a_file)], "is a file, not a folder"),
        (["--out", str(a_file / "sub")], "a parent is a file"),
        (["--out", "/sys/srl_plan_out"], "cannot create the folder"),
        (["--out", "/proc/self"], "cannot write into this folder"),
        (["--knots-per-second", "0"], "--knots-per-second 0.0: must be in [1, 1000]"),
    ]
    deep_params = tmp_path / "deep_params.toml"
    deep_params.write_text("arm = " + "[" * 400 + "]" * 400 + "\n")
    cases.append((["--params", str(deep_params)], "nested deeper than"))
    for extra, fragment in cases:
        start = time.perf_counter()
        rc, out, err = run_cli(["plan", str(task), *extra])
        assert rc == 2, (extra, err)
        assert fragment in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, (extra, err)
        assert time.perf_counter() - start < 5.0  # before the planner is built
