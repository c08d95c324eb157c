"""Wall times of the real ``srl-plan`` commands in fresh processes, printed as one JSON line.

``{"plan_cold_s", "plan_warm_s", "plan_new_horizon_s", "check_s", "explore_s"}``, each the median of ``REPEATS`` runs:

* ``plan_cold_s``: ``srl-plan plan tasks/panel_hold_drilling.toml`` with an empty disk cache
  (a new temporary ``$SRL_CACHE`` each run);
* ``plan_warm_s``: the same with the cache that the cold run filled;
* ``plan_new_horizon_s``: then the same task with its hold 0.1 s shorter (each run 0.1 s more): a new
  problem structure (another horizon) of the same knot roles, the user's "change a duration, plan
  again";
* ``check_s``: ``srl-plan check`` (the shipped task library), warm cache;
* ``explore_s``: ``srl-plan explore --no-progress`` (the default sweep), warm cache; ``null`` with
  ``--no-explore`` (it is the long one).

Run: ``.venv/bin/python benchmarks/bench_cli.py [--repeats N] [--no-explore]``
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRL_PLAN = str(Path(sys.executable).with_name("srl-plan"))
TASK = str(ROOT / "tasks" / "panel_hold_drilling.toml")


HOLD_S = 5.0  # [s] the task's hold phase


def _with_hold(text: str, hold_s: float) -> str:
    """The task file ``text`` with its hold phase lasting ``hold_s`` [s]."""
    old = f'kind = "hold"\nduration_s = {HOLD_S}'
    if old not in text:
        raise SystemExit(f"{TASK}: no hold phase of {HOLD_S} s to shorten")
    return text.replace(old, f'kind = "hold"\nduration_s = {hold_s:.2f}')


def _wall(args: list[str], cache: str) -> float:
    env = {**os.environ, "SRL_CACHE": cache}
    t0 = time.perf_counter()
    subprocess.run([SRL_PLAN, *args], cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    repeats = int(sys.argv[sys.argv.index("--repeats") + 1]) if "--repeats" in sys.argv else 3
    cold, warm, horizon, check, explore = [], [], [], [], []
    with tempfile.TemporaryDirectory() as shared:
        for i in range(repeats):
            with tempfile.TemporaryDirectory() as empty:
                cold.append(_wall(["plan", TASK], empty))
                warm.append(_wall(["plan", TASK], empty))
                shorter = Path(empty) / "shorter_hold.toml"
                shorter.write_text(_with_hold(Path(TASK).read_text(), HOLD_S - 0.1 * (i + 1)))
                horizon.append(_wall(["plan", str(shorter)], empty))
        _wall(["check"], shared)  # fills the shared cache
        for _ in range(repeats):
            check.append(_wall(["check"], shared))
        if "--no-explore" not in sys.argv:
            for _ in range(repeats):
                explore.append(_wall(["explore", "--no-progress"], shared))

    def med(xs):
        return round(statistics.median(xs), 3) if xs else None

    print(
        json.dumps(
            {
                "plan_cold_s": med(cold),
                "plan_warm_s": med(warm),
                "plan_new_horizon_s": med(horizon),
                "check_s": med(check),
                "explore_s": med(explore),
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
