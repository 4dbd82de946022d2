"""What the from-scratch residual's action space can express: RC's law family clipped to it.

The from-scratch residual agent (``ppo_residual``) acts with v = s a, a in [−1, 1], s =
``residual_scale`` = 100 N, held for frame_skip 5 control steps (``residual_base="position"``, the
learner-friendly default: a uniformly random action never ends an episode).  Here RC's law
(eq. 8) with a sweep of gains, computed from the same observation and clipped to that space
(:class:`agents.analytic.BoundedReactionCompensation`), runs on the scenarios of issue 10's targets
(nominal regulation and tracking, the randomized and out-of-range held-out splits, the 100 N m
torque limit) at s of 100, 2000 and 3e4 N and frame_skip 5 and 1, beside RC itself and the shipped
``ppo_residual`` seeds.  The gains are the paper's and five pole placements of the gains mode
(ζ 1.2, p 1.5 1/s, ωf from slow to the fastest stable on K̂e).  s = 3e4 N at frame_skip 1 with
the paper's gains is RC (its full-range input saturates at 3e4 N too): the check row.

    python benchmarks/replacement_ceiling.py [--episodes 50] [--out results/replacement_ceiling]

Prints a markdown table (mean RMS force error, N, over the held-out episodes; ✗k: k terminated)
and writes replacement_ceiling.json (config, versions, every row) and replacement_ceiling.csv.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import time
from pathlib import Path

import numpy as np

from agents.analytic import BOUNDED_ENV_KWARGS, NOMINAL_STIFFNESS, BoundedReactionCompensation
from agents.evaluation import (PolicySpec, configuration_of, configurations, default_scenarios, learned_spec,
                               run_benchmark, shipped_agent_dirs)
from agents.training import package_versions
from rcforce_gym import actions, control

#: the scenarios issue 10's targets name
TARGET_SCENARIOS = ("regulation", "tracking", "randomized", "randomized_ood", "torque_limited_regulation",
                    "torque_limited_tracking")  # fmt: skip
#: gains actions of the poles parametrization (ωf from low to the top of the box; ζ 1.2, p 1.5 1/s)
POLE_ACTIONS = {"poles_a0-0.5": (-0.5, 1.0, -0.3), "poles_a0+0.0": (0.0, 1.0, -0.3), "poles_a0+0.3": (0.3, 1.0, -0.3),
                "poles_a0+0.7": (0.7, 1.0, -0.3), "poles_a0+1.0": (1.0, 1.0, -0.3)}  # fmt: skip
SCALES = (100.0, 2000.0, 30000.0)
FRAME_SKIPS = (5, 1)
#: the from-scratch agent's own interface (agents/trained/ppo_residual_s*/agent.json)
AGENT_INTERFACE = (100.0, 5)


def law_gains() -> dict[str, tuple[float, float, float]]:
    """(kfp (1), kfv (s), kfi (1/s)) per law: the paper's and the poles actions' on the nominal K̂e."""
    g = control.PositionGains()
    laws = {"paper": (control.PAPER_KFP, control.PAPER_KFV, control.PAPER_KFI)}
    for name, a in POLE_ACTIONS.items():
        laws[name] = tuple(float(x) for x in actions.action_to_pole_gains(np.array(a), NOMINAL_STIFFNESS, g.ka, g.kv, g.kp))
    return laws


def specs(laws) -> list[PolicySpec]:
    out = [PolicySpec("reaction_compensation", "reaction_compensation")]
    for (name, gains), scale, skip in itertools.product(laws.items(), SCALES, FRAME_SKIPS):
        kw = {**BOUNDED_ENV_KWARGS, "residual_scale": scale, "frame_skip": skip}
        factory = (lambda env, gains=gains: BoundedReactionCompensation(env, *gains))
        out.append(PolicySpec(f"{name}|s{scale:g}|fs{skip}", "object", {"policy": factory, "mode": "residual", "env_kwargs": kw}))
    out += [learned_spec(d) for d in shipped_agent_dirs() if d.name.startswith("ppo_residual_s")]
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=50, help="held-out episodes per randomized split (default: %(default)s)")
    ap.add_argument("--out", default="results/replacement_ceiling", help="output folder (default: %(default)s)")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    laws = law_gains()
    scenarios = [s for s in default_scenarios(args.episodes) if s.name in TARGET_SCENARIOS]
    start = time.perf_counter()
    rows = run_benchmark(specs(laws), scenarios)
    seconds = time.perf_counter() - start
    confs = configurations([{k: v for k, v in r.items() if k != "record"} for r in rows])
    terminated = {}
    for r in rows:
        key = (configuration_of(r["policy"]), r["scenario"])
        terminated[key] = terminated.get(key, 0) + int(bool(r["terminated"]))
    table = []
    for c in confs:
        law, scale, skip = (c["configuration"].split("|") + ["", ""])[:3]
        table.append({"policy": law, "residual_scale_N": scale[1:] or None, "frame_skip": skip[2:] or None,
                      "scenario": c["scenario"], "rms_force_error_N": c["metrics"]["rms_force_error_N"]["mean"],
                      "terminated": terminated[(c["configuration"], c["scenario"])], "episodes": c["n_episodes"]})  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {"config": {"episodes": args.episodes, "scenarios": list(TARGET_SCENARIOS), "scales_N": list(SCALES),
                      "frame_skips": list(FRAME_SKIPS), "laws": {k: list(v) for k, v in laws.items()},
                      "seconds": seconds}, "versions": package_versions(), "rows": table}  # fmt: skip
    (out / "replacement_ceiling.json").write_text(json.dumps(doc, indent=2))
    with open(out / "replacement_ceiling.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    print(markdown(table, laws))
    print(f"\n{len(rows)} episodes in {seconds:.0f} s; written to {out}/")


def markdown(table, laws) -> str:
    """One line per (law, s, frame_skip), the scenarios as columns."""
    cells: dict[tuple, dict[str, str]] = {}
    for r in table:
        v = r["rms_force_error_N"]
        text = "–" if v is None else f"{v:.3g}" + (f" ✗{r['terminated']}" if r["terminated"] else "")
        cells.setdefault((r["policy"], r["residual_scale_N"], r["frame_skip"]), {})[r["scenario"]] = text
    head = "| law (kfp, kfv, kfi) | s (N) | frame_skip | " + " | ".join(TARGET_SCENARIOS) + " |"
    lines = [head, "|" + "---|" * (3 + len(TARGET_SCENARIOS))]
    for (law, scale, skip), row in cells.items():
        gains = laws.get(law)
        label = f"{law} ({gains[0]:.0f}, {gains[1]:.2f}, {gains[2]:.0f})" if gains else law
        if (scale, skip) == (f"{AGENT_INTERFACE[0]:g}", str(AGENT_INTERFACE[1])):
            label += " ·"
        lines.append(f"| {label} | {scale or '–'} | {skip or '–'} | " + " | ".join(row.get(s, "") for s in TARGET_SCENARIOS) + " |")
    lines.append("\n· the from-scratch agent's own space (s 100 N, frame_skip 5); reaction_compensation: the paper's "
                 "law on its full-range input at 1 kHz; ppo_residual: the shipped seeds' mean")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
