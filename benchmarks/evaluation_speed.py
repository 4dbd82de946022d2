"""How long a user waits for ``rcforce-evaluate`` and the README's code block, beside Reacher-v5's and MuJoCo's
rates, in one process: the numbers of docs/speed.md's table "What a user waits for".

Each evaluation runs as the user runs it (a fresh ``python -m rcforce_gym.evaluation``, imports included) and
is timed on the wall clock; its budget.json says how much of its rollouts' work was MuJoCo's stepping.  The
README's code block (its python block that trains PPO) runs as a script of its own, in a scratch folder.  In the
same process: Gymnasium's Reacher-v5 (random actions, steps/s) and MuJoCo's batch stepping alone (the project's
physics, steps/s), with :mod:`env_speed`'s functions, so that the ratios compare figures of one machine at one
time.

    python benchmarks/evaluation_speed.py [--runs default quick full readme] [--seconds 2] [--check]

Prints each time with the ratios and the targets: the default run ≤ 50 s, ``--quick`` ≤ 8 s, the README's code
block ≤ 60 s and MuJoCo's share of the default run's rollouts ≥ 80 % (``--check``: exit 1 where one is missed);
then the rows of docs/speed.md's table.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from env_speed import physics_ceiling, single_env

ROOT = Path(__file__).resolve().parents[1]
#: the targets: the wall seconds of each run, MuJoCo's least share of the default run's rollouts
TARGETS = {"default_s": 50.0, "quick_s": 8.0, "readme_s": 60.0, "default_mujoco_share": 0.8}
FLAGS = {"default": [], "quick": ["--quick"], "full": ["--full"]}
#: what can be timed: the evaluations, and the README's code block (its python block that trains)
RUNS = (*FLAGS, "readme")
#: docs/speed.md's name of each run
ROW_NAMES = {"default": "`rcforce-evaluate` (the default)", "quick": "`rcforce-evaluate --quick`",
             "full": "`rcforce-evaluate --full`", "readme": "the README's code block (PPO, 100,000 steps)"}  # fmt: skip


def readme_block(readme: Path = ROOT / "README.md") -> str:
    """The README's python code block that trains (the one that calls ``.learn(``)."""
    blocks = re.findall(r"^```python\n(.*?)^```", readme.read_text(), flags=re.MULTILINE | re.DOTALL)
    training = [b for b in blocks if ".learn(" in b]
    if len(training) != 1:
        raise ValueError(f"README.md should have one python block that trains, has {len(training)}")
    return training[0]


def timed_readme() -> dict:
    """The README's code block as a script in a process of its own, in a scratch folder: its wall seconds."""
    with tempfile.TemporaryDirectory() as tmp:
        began = time.perf_counter()
        subprocess.run([sys.executable, "-c", readme_block()], cwd=tmp, check=True, capture_output=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})  # fmt: skip
        return {"wall_s": time.perf_counter() - began}


def timed_evaluation(run: str) -> dict:
    """One evaluation (``run``: "default" or "quick") in a process of its own: its wall seconds and budget."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / run
        cmd = [sys.executable, "-m", "rcforce_gym.evaluation", *FLAGS[run], "--out", str(out)]
        began = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        wall = time.perf_counter() - began
        return {"wall_s": wall, "budget": json.loads((out / "budget.json").read_text())}


def targets_missed(res: dict) -> list[str]:
    """The targets of :data:`TARGETS` this measurement missed (a run not measured misses none)."""
    missed = []
    for run in RUNS:
        if run in res["runs"] and f"{run}_s" in TARGETS and res["runs"][run]["wall_s"] > TARGETS[f"{run}_s"]:
            missed.append(f"{run} {res['runs'][run]['wall_s']:.1f} s > {TARGETS[f'{run}_s']:.0f} s")
    share = res["runs"].get("default", {}).get("budget", {}).get("mujoco_share_of_rollouts")
    if share is not None and share < TARGETS["default_mujoco_share"]:
        missed.append(f"MuJoCo's share of the default rollouts {100 * share:.0f} % < 80 %")
    return missed


def table_rows(res: dict, when: str | None = None) -> list[str]:
    """docs/speed.md's rows of this measurement: what, the wall time, Reacher-v5's rate beside it, and when and on
    which commit (``when``: the date and commit, default today's and the checkout's HEAD)."""
    if when is None:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=False).stdout.strip() or "unknown"  # fmt: skip
        when = f"{time.strftime('%Y-%m-%d')}, {head}"
    return [f"| {ROW_NAMES[run]} | {r['wall_s']:.1f} s | {res['reacher_v5']:,.0f} steps/s | {when} |"
            for run, r in res["runs"].items()]  # fmt: skip


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", nargs="*", default=["default", "quick"], choices=RUNS,
                    help="what to time: evaluations, the README's code block (default: default quick)")  # fmt: skip
    ap.add_argument("--seconds", type=float, default=2.0, help="seconds per rate measurement (default: %(default)s)")
    ap.add_argument("--check", action="store_true", help="exit 1 where a target is missed")
    args = ap.parse_args(argv)
    import gymnasium as gym

    res: dict = {"reacher_v5": single_env(gym.make("Reacher-v5"), args.seconds, scale=1.0)}
    res["mujoco_batch"] = physics_ceiling(256, 2, args.seconds)
    reacher = res["reacher_v5"]
    print(f"Reacher-v5 (random actions): {reacher:10,.0f} steps/s")
    print(f"MuJoCo batch stepping (N = 256, 2 threads): {res['mujoco_batch']:10,.0f} sim steps/s "
          f"= {res['mujoco_batch'] / reacher:.2f} x Reacher-v5")  # fmt: skip
    res["runs"] = {run: timed_readme() if run == "readme" else timed_evaluation(run) for run in args.runs}
    for run, r in res["runs"].items():
        if run == "readme":
            print(f"README's code block: {r['wall_s']:6.1f} s (target ≤ {TARGETS['readme_s']:.0f} s)")
            continue
        b = r["budget"]
        target = f" (target ≤ {TARGETS[f'{run}_s']:.0f} s)" if f"{run}_s" in TARGETS else ""
        rate = b["control_steps"] / r["wall_s"]
        share = b["mujoco_share_of_rollouts"]
        print(f"{run:8s} evaluation: {r['wall_s']:6.1f} s{target}; "
              f"{b['control_steps']:,} control steps = {rate:9,.0f} per wall s = {rate / reacher:.2f} x Reacher-v5 "
              f"= {rate / res['mujoco_batch']:.3f} x MuJoCo's batch rate; MuJoCo {100 * share:.0f} % of the rollouts' "
              f"work (rollouts {b['rollouts_s']:.1f} s, figures {b['figures_s']:.1f} s, reports {b['reports_s']:.1f} s)")  # fmt: skip
    missed = targets_missed(res)
    print("every target met" if not missed else "missed: " + "; ".join(missed))
    print("docs/speed.md's rows:")
    for row in table_rows(res):
        print(row)
    if args.check and missed:
        raise SystemExit(1)
    return res


if __name__ == "__main__":
    main()
