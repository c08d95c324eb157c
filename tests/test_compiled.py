"""The compiler runner and the assembly's index data (srl_planner.planning.compiled)."""

from __future__ import annotations

import sys
import time

import casadi as ca
import numpy as np
import pytest

from srl_planner.planning import compiled

pytestmark = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler: nothing is compiled")


def _python(code: str) -> list[str]:
    return [sys.executable, "-c", code]


def test_commands_run_side_by_side_and_the_next_starts_when_one_ends(tmp_path, monkeypatch):
    """Two workers, one long and three short jobs: the short ones run one after another beside the long one."""
    monkeypatch.setenv("SRL_WORKERS", "2")
    log = tmp_path / "log"
    job = (
        "import sys, time; open({log!r}, 'a').write('%s %r\\n' % (sys.argv[1], time.time()));"
        " time.sleep(float(sys.argv[2]))"
    )
    commands = [[*_python(job.format(log=str(log))), name, seconds] for name, seconds in
                (("long", "2.0"), ("a", "0.2"), ("b", "0.2"), ("c", "0.2"))]  # fmt: skip
    compiled.run_compilers(commands)
    started = {name: float(t) for name, t in (line.split() for line in log.read_text().splitlines())}
    assert sorted(started) == ["a", "b", "c", "long"]
    # in pairs, c would wait for the long job (2 s); rolling, it starts after a and b (0.2 s each)
    assert started["c"] - started["long"] < 1.5, started


def test_a_generator_of_commands_writes_the_next_while_the_first_runs(tmp_path, monkeypatch):
    """The knot roles' C is written as the compilers run: the second command is made after the first started."""
    monkeypatch.setenv("SRL_WORKERS", "2")
    started = tmp_path / "started"
    seen = []

    def commands():
        yield _python(f"import time; open({str(started)!r}, 'w'); time.sleep(1.0)")
        deadline = time.monotonic() + 5.0
        while not started.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        seen.append(started.exists())  # the first command runs while this one is written
        yield _python("pass")

    compiled.run_compilers(commands())
    assert seen == [True]


def test_a_failing_command_names_its_error_and_stops_the_others(tmp_path, monkeypatch):
    monkeypatch.setenv("SRL_WORKERS", "2")
    marker = tmp_path / "finished"
    slow = _python(f"import time; time.sleep(3); open({str(marker)!r}, 'w')")
    failing = _python("import sys; sys.stderr.write('x.c:1: error: no such thing\\n'); sys.exit(1)")
    t0 = time.perf_counter()
    with pytest.raises(RuntimeError, match="C compiler failed: x.c:1: error: no such thing"):
        compiled.run_compilers([slow, failing])
    assert time.perf_counter() - t0 < 2.5
    time.sleep(0.1)
    assert not marker.exists()  # the slow one was stopped


def test_a_compiler_writing_more_than_a_pipe_holds_does_not_block(monkeypatch):
    """1 MB of warnings on stderr (a pipe holds 64 KB): the command still finishes and is read."""
    monkeypatch.setenv("SRL_WORKERS", "1")
    loud = _python("import sys; sys.stderr.write('warning: w\\n' * 100000)")
    t0 = time.perf_counter()
    compiled.run_compilers([loud, loud])
    assert time.perf_counter() - t0 < 30.0


def test_a_compiler_over_its_time_is_stopped(monkeypatch):
    monkeypatch.setattr(compiled, "TIMEOUT_S", 0.3)
    t0 = time.perf_counter()
    with pytest.raises(RuntimeError, match="ran over 0.3 s"):
        compiled.run_compilers([_python("import time; time.sleep(20)")])
    assert time.perf_counter() - t0 < 5.0


def _functions():
    """Functions shaped like the oracle's assembly: little code, large index data (a scatter and its Jacobian)."""
    n = 5000
    perm = np.random.default_rng(1).permutation(n)
    X, P = ca.MX.sym("x", n), ca.MX.sym("p", 2)
    y = X[perm.tolist()] * P[0] - P[1] * X
    return {
        "nlp_f": ca.Function("nlp_f", [X, P], [ca.sumsqr(y)]),
        "nlp_g": ca.Function("nlp_g", [X, P], [y]),
        "nlp_jac_g": ca.Function("nlp_jac_g", [X, P], [ca.jacobian(y, X)]),
    }, n


@pytest.mark.parametrize("data_apart", [True, False])
def test_the_library_with_its_index_data_apart_equals_the_functions(tmp_path, monkeypatch, data_apart):
    """The values of the compiled library equal CasADi's own evaluation, with the index data apart or in the C."""
    functions, n = _functions()
    monkeypatch.setattr(compiled, "ORACLE_NAMES", tuple(functions))
    monkeypatch.setattr(compiled, "_DATA_APART", [data_apart])
    seen = []
    apart = compiled._index_data_apart
    monkeypatch.setattr(compiled, "_index_data_apart", lambda src: seen.append(out := apart(src)) or out)
    target = tmp_path / "lib.so"
    compiled.compile_functions(functions, target)
    assert bool(seen and seen[0] is not None) == data_apart  # the large arrays went apart (or stayed)
    rng = np.random.default_rng(3)
    x, p = rng.normal(size=n), rng.normal(size=2)
    for name, fn in functions.items():
        lib = ca.external(name, str(target))
        ours, theirs = lib(x, p), fn(x, p)
        assert ours.sparsity() == theirs.sparsity()
        np.testing.assert_array_equal(np.array(ours.nonzeros()), np.array(theirs.nonzeros()))


@pytest.mark.parametrize("data_apart", [True, False])
def test_the_assembly_in_two_files_links_into_one_library(tmp_path, monkeypatch, data_apart):
    """Names of both C files (the same index arrays in each, under one name per file) in one library, exact."""
    functions, n = _functions()
    X, P = ca.MX.sym("x", n), ca.MX.sym("p", 2)
    y = functions["nlp_g"](X, P)
    functions |= {  # second-file names holding the first file's arrays again
        "nlp_grad_f": ca.Function("nlp_grad_f", [X, P], [ca.gradient(ca.sumsqr(y), X)]),
        "nlp_hess_l": ca.Function("nlp_hess_l", [X, P], [ca.jacobian(y, X) * P[1]]),
    }
    monkeypatch.setattr(compiled, "ORACLE_NAMES", tuple(functions))
    monkeypatch.setattr(compiled, "_DATA_APART", [data_apart])
    assert compiled._files_of(functions) == [("nlp_f", "nlp_g", "nlp_jac_g"), ("nlp_grad_f", "nlp_hess_l")]
    commands = []
    run = compiled.run_compilers
    monkeypatch.setattr(compiled, "run_compilers", lambda cmds: commands.append(cmds) or run(cmds))
    target = tmp_path / "lib.so"
    compiled.compile_functions(functions, target)
    assert [len(c) for c in commands] == [2, 1]  # the two files side by side, then the link
    assert compiled._DATA_APART == [data_apart]
    x, p = np.random.default_rng(4).normal(size=n), np.array([0.7, -1.3])
    for name, fn in functions.items():
        ours, theirs = ca.external(name, str(target))(x, p), fn(x, p)
        assert ours.sparsity() == theirs.sparsity()
        np.testing.assert_array_equal(np.array(ours.nonzeros()), np.array(theirs.nonzeros()))


def test_an_assembler_refusing_the_index_data_falls_back_to_the_plain_c(tmp_path, monkeypatch):
    functions, n = _functions()
    monkeypatch.setattr(compiled, "ORACLE_NAMES", tuple(functions))
    monkeypatch.setattr(compiled, "_DATA_APART", [True])
    apart = compiled._index_data_apart

    def broken(source):
        assembly = apart(source)
        assembly.write_text(assembly.read_text() + "\tnot_an_instruction\n")
        return assembly

    monkeypatch.setattr(compiled, "_index_data_apart", broken)
    target = tmp_path / "lib.so"
    compiled.compile_functions(functions, target)
    assert compiled._DATA_APART == [False]  # not tried again in this process
    x, p = np.linspace(-1, 1, n), np.array([0.5, -2.0])
    np.testing.assert_array_equal(np.array(ca.external("nlp_g", str(target))(x, p)), np.array(functions["nlp_g"](x, p)))


def test_a_stopped_command_takes_the_programs_it_started_with_it(tmp_path, monkeypatch):
    """A compiler driver's own programs (cc1, as, ld) stop with it: nothing runs on once a command failed."""
    monkeypatch.setenv("SRL_WORKERS", "2")
    started, finished = tmp_path / "started", tmp_path / "finished"
    child = f"import time; time.sleep(0.5); open({str(finished)!r}, 'w')"
    driver = _python(
        f"import subprocess, sys, time; subprocess.Popen([sys.executable, '-c', {child!r}]);"
        f" open({str(started)!r}, 'w'); time.sleep(20)"
    )
    failing = _python(
        f"import os, sys, time\nwhile not os.path.exists({str(started)!r}): time.sleep(0.01)\nsys.exit(1)"
    )
    with pytest.raises(RuntimeError, match="C compiler failed"):
        compiled.run_compilers([driver, failing])
    assert started.exists()
    time.sleep(0.7)
    assert not finished.exists()  # the driver's child was stopped too


def _source(tmp_path, arrays: str):
    source = tmp_path / "oracle.c"
    source.write_text("#ifndef casadi_int\n#define casadi_int long long int\n#endif\n" + arrays)
    return source


def test_index_data_in_another_spelling_stays_in_the_c(tmp_path):
    """Only plain decimal initialisers go apart; a trailing comma, a suffix or hex stays as CasADi wrote it."""
    values = ", ".join(map(str, range(-1, 299)))
    odd = [
        f"static const casadi_int casadi_s1[300] = \n  {{{values}, }};",
        "static const casadi_int casadi_s2[300] = {" + ", ".join(["1LL"] * 300) + "};",
        "static const casadi_int casadi_s3[300] = {" + ", ".join(["0x10"] * 300) + "};",
    ]
    source = _source(tmp_path, f"static const casadi_int casadi_s0[300] = \n  {{{values}}};\n" + "\n".join(odd) + "\n")
    assert compiled._index_data_apart(source) is not None
    text = source.read_text()
    assert "#define casadi_s0 srl_data_oracle_casadi_s0" in text and all(line in text for line in odd)
    data = np.frombuffer(source.with_suffix(".bin").read_bytes(), dtype=np.int64)
    np.testing.assert_array_equal(data, np.arange(-1, 299))


def _small_functions():
    n = 300  # its Jacobian's sparsity: 902 integers, apart
    perm = np.random.default_rng(1).permutation(n)
    X, P = ca.MX.sym("x", n), ca.MX.sym("p", 2)
    y = X[perm.tolist()] * P[0] - P[1] * X
    return {
        "nlp_g": ca.Function("nlp_g", [X, P], [y]),
        "nlp_jac_g": ca.Function("nlp_jac_g", [X, P], [ca.jacobian(y, X)]),
    }


def test_index_data_apart_in_a_folder_whose_name_needs_quoting(tmp_path, monkeypatch):
    functions = _small_functions()
    monkeypatch.setattr(compiled, "ORACLE_NAMES", tuple(functions))
    monkeypatch.setattr(compiled, "_DATA_APART", [True])
    target = tmp_path / 'a "quoted\\ folder' / "lib.so"
    compiled.compile_functions(functions, target)
    assert compiled._DATA_APART == [True]  # the assembler read the data: no fallback
    x, p = np.linspace(-1, 1, 300), np.array([0.5, -2.0])
    jac = ca.external("nlp_jac_g", str(target))(x, p)
    assert jac.sparsity() == functions["nlp_jac_g"](x, p).sparsity()


def test_a_compile_failing_for_another_reason_keeps_the_index_data_apart(tmp_path, monkeypatch):
    """A broken stage object fails the plain C as well: the error is raised, the next compile still tries."""
    functions = _small_functions()
    monkeypatch.setattr(compiled, "ORACLE_NAMES", tuple(functions))
    monkeypatch.setattr(compiled, "_DATA_APART", [True])
    with pytest.raises(RuntimeError, match="C compiler failed"):
        compiled.compile_functions(functions, tmp_path / "lib.so", (b"not an object file",))
    assert compiled._DATA_APART == [True]


def test_a_compile_over_its_time_is_not_run_again_on_the_plain_c(tmp_path, monkeypatch):
    """A timed-out compile with the index data apart raises at once: the plain C would take as long again."""
    functions, _ = _functions()
    monkeypatch.setattr(compiled, "ORACLE_NAMES", tuple(functions))
    monkeypatch.setattr(compiled, "_DATA_APART", [True])
    calls = []

    def over_time(commands):
        calls.append(commands)
        raise compiled.CompilerTimeout("C compiler ran over 300 s")

    monkeypatch.setattr(compiled, "run_compilers", over_time)
    with pytest.raises(compiled.CompilerTimeout):
        compiled.compile_functions(functions, tmp_path / "lib.so")
    assert len(calls) == 1 and compiled._DATA_APART == [True]
