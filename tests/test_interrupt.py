"""A Ctrl-C that a library swallows still stops the command (srl_planner/core/interrupt.py)."""

import contextlib
import io
import os
import signal
import sys
import time

import pytest

from srl_planner import cli
from srl_planner.commands import actuator
from srl_planner.core import interrupt
from srl_planner.planning import compiled
from srl_planner.progress import Stages


@pytest.fixture
def installed():
    """The CLI's handler for the test's length; Python's own handler and a clear flag afterwards."""
    before = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    interrupt.install()
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)
        interrupt.handled()


def _swallowed_sigint() -> None:
    """What CasADi's wrapper does with a Ctrl-C that lands in it: caught, and the work goes on."""
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)  # the handler runs here, in the main thread
    except KeyboardInterrupt:
        pass


def test_a_swallowed_sigint_is_raised_again_at_the_next_stage(installed):
    _swallowed_sigint()
    assert interrupt.requested()
    with pytest.raises(KeyboardInterrupt):
        Stages("plan", quiet=True).start("solving")


def test_without_a_sigint_or_once_handled_nothing_is_raised(installed):
    Stages("plan", quiet=True).start("solving")  # no SIGINT: goes on
    _swallowed_sigint()
    interrupt.handled()  # e.g. the viewer, which stops on Ctrl-C by design
    Stages("plan", quiet=True).start("solving")
    interrupt.check()


def test_install_starts_with_a_clear_flag(installed):
    _swallowed_sigint()
    interrupt.install()  # the next command of the same process
    assert not interrupt.requested()


def test_a_command_that_ran_past_a_swallowed_sigint_exits_130(monkeypatch):
    """The command returns 0 after a library swallowed the Ctrl-C: the CLI still says interrupted (130)."""
    before = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)

    def run(args):
        _swallowed_sigint()
        return 0

    monkeypatch.setattr(actuator, "run", run)
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            rc = cli.main(["actuator", "--json"])
    finally:
        signal.signal(signal.SIGINT, before)
        interrupt.handled()
    assert rc == 130
    assert err.getvalue().strip() == "srl-plan actuator: interrupted"


def test_a_sigint_swallowed_while_a_source_is_written_stops_the_compilers(installed, tmp_path, monkeypatch):
    """The stage C is written between compiler launches (a generator): a Ctrl-C lost there stops them all."""
    monkeypatch.setenv("SRL_WORKERS", "2")
    marker = tmp_path / "finished"
    slow = [sys.executable, "-c", f"import time; time.sleep(3); open({str(marker)!r}, 'w')"]

    def commands():
        yield slow
        _swallowed_sigint()
        yield [sys.executable, "-c", "pass"]

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        compiled.run_compilers(commands())
    assert time.perf_counter() - t0 < 2.5
    time.sleep(0.1)
    assert not marker.exists()  # the slow one was stopped
