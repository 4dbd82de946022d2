"""What the from-scratch agents' action spaces can express: RC's law family clipped to them.

The from-scratch residual agent (``ppo_residual``) acts with v = s a, a in [−1, 1], s =
``residual_scale`` = 100 N, held for frame_skip 5 control steps (``residual_base="position"``);
the from-scratch torque agent (``ppo_torque``) with τ = τ_servo(v = 0) + s_τ a, s_τ =
``torque_scale`` = 50 N m, held for frame_skip 10 (``torque_base="servo"``).  Both are the
learner-friendly defaults: a uniformly random action never ends an episode.

Here RC's law (eq. 8), with the paper's gains and five pole placements of the gains mode (ζ 1.2,
p 1.5 1/s, ωf from slow to the fastest stable on K̂e), is computed from the same observation and
clipped to each space (:class:`rcforce_gym.agents.analytic.BoundedReactionCompensation`,
:class:`rcforce_gym.agents.analytic.BoundedTorqueReactionCompensation`), at the agent's scale and wider ones,
at its decision period and at every control step, on the scenarios of the replacing configurations' targets (nominal
regulation and tracking, the randomized and out-of-range held-out splits, the 100 N m torque
limit), beside RC itself and the shipped seeds.  The widest scale at frame_skip 1 with the paper's
gains is RC (its full-range input saturates at 3e4 N too): the check row.  Each space's table is
followed by how many of 20 uniformly random-action episodes survive (nominal wall, seed 0: whether random
exploration reaches the wall and survives) at each scale and frame skip.

    python benchmarks/replacement_ceiling.py [--space residual torque] [--episodes 50] [--laws paper ...]
                                             [--out benchmarks/results/replacement_ceiling]

For the residual space the benchmark also bounds *every* policy, learned or not, at any decision
rate (:func:`rcforce_gym.agents.bounds.any_policy_bound`): with |v_x| ≤ s the tip reaches each depth into the
wall no faster than under v_x = +s throughout, so the force's first rise to fd takes a least time,
and its error a least sum, on each regulation episode's own wall (nominal and both held-out
splits); and it runs :class:`rcforce_gym.agents.bounds.PushBrake`, an oracle told the nominal wall, to show
how near a policy can come.

Prints markdown tables (mean RMS force error, N, over the held-out episodes; ✗k: k terminated)
and writes replacement_ceiling.json (config, versions, every row) and replacement_ceiling.csv.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rcforce_gym import actions, control
from rcforce_gym.agents.analytic import (
    BOUNDED_ENV_KWARGS,
    BOUNDED_TORQUE_ENV_KWARGS,
    NOMINAL_STIFFNESS,
    BoundedReactionCompensation,
    BoundedTorqueReactionCompensation,
)
from rcforce_gym.agents.bounds import PushBrake, any_policy_bound, regulation_walls
from rcforce_gym.measurement.statistics import configuration_of, configurations
from rcforce_gym.policies.specs import PolicySpec, learned_spec, shipped_agent_dirs
from rcforce_gym.protocol.distributions import OUT_OF_RANGE
from rcforce_gym.protocol.scenarios import Scenario
from rcforce_gym.protocol.splits import HELD_OUT_SEED
from rcforce_gym.provenance import package_versions
from rcforce_gym.running.rollout import evaluate
from rcforce_gym.running.runner import run_benchmark
from rcforce_gym.tasks import TASKS
from rcforce_gym.vector import ContactForceVectorEnv

#: the scenarios the replacing configurations' targets name: the ideal arm's (the benchmark they were set on,
#: before the rated arm), with the paper's tared sensor
TARGET_SCENARIOS = (
    "regulation",
    "tracking",
    "randomized",
    "randomized_ood",
    "torque_limited_regulation",
    "torque_limited_tracking",
)
#: the 100 N m actuator of the ideal arm's torque-limited scenarios
TORQUE_LIMIT = 100.0


def target_scenarios(episodes: int) -> list[Scenario]:
    """The ideal arm's scenarios of :data:`TARGET_SCENARIOS`, ``episodes`` held-out episodes per randomized split
    (the seeds of the evaluation's held-out splits)."""
    held_out = tuple(range(HELD_OUT_SEED, HELD_OUT_SEED + episodes))
    ood = tuple(range(HELD_OUT_SEED + 50_000, HELD_OUT_SEED + 50_000 + episodes))
    tare = {"tare_force": True}
    scenarios = [Scenario(task, task, {"task": task, **tare}, (0,)) for task in ("regulation", "tracking")]
    scenarios += [
        Scenario("randomized", "randomized", {"task": "regulation", "randomize": True, **tare}, held_out),
        Scenario("randomized_ood", "randomized_ood", {"task": "regulation", "randomize": dict(OUT_OF_RANGE), **tare},
                 ood),
    ]  # fmt: skip
    scenarios += [
        Scenario(f"torque_limited_{task}", "torque_limited", {"task": task, "torque_limit": TORQUE_LIMIT, **tare}, (0,))
        for task in ("regulation", "tracking")
    ]
    return scenarios


#: gains actions of the poles parametrization (ωf from low to the top of the box; ζ 1.2, p 1.5 1/s)
POLE_ACTIONS = {
    "poles_a0-0.5": (-0.5, 1.0, -0.3),
    "poles_a0+0.0": (0.0, 1.0, -0.3),
    "poles_a0+0.3": (0.3, 1.0, -0.3),
    "poles_a0+0.7": (0.7, 1.0, -0.3),
    "poles_a0+1.0": (1.0, 1.0, -0.3),
}


@dataclass(frozen=True)
class Space:
    """A from-scratch agent's action space and the wider ones it is compared with."""

    name: str
    policy: type
    env_kwargs: dict
    scale_kwarg: str  #: the env argument that sets the scale
    unit: str
    scales: tuple[float, ...]
    frame_skips: tuple[int, ...]  #: the agent's first, then every control step
    agent: str  #: the shipped configuration that learns in it (its scale is scales[0])


SPACES = {
    "residual": Space(
        "residual",
        BoundedReactionCompensation,
        BOUNDED_ENV_KWARGS,
        "residual_scale",
        "N",
        (100.0, 200.0, 2000.0, 30000.0),
        (5, 1),
        "ppo_residual",
    ),
    "torque": Space(
        "torque",
        BoundedTorqueReactionCompensation,
        BOUNDED_TORQUE_ENV_KWARGS,
        "torque_scale",
        "N m",
        (50.0, 200.0, 1000.0, 100000.0),
        (10, 1),
        "ppo_torque",
    ),
}


def law_gains() -> dict[str, tuple[float, float, float]]:
    """(kfp (1), kfv (s), kfi (1/s)) per law: the paper's and the poles actions' on the nominal K̂e."""
    g = control.PositionGains()
    laws = {"paper": (control.PAPER_KFP, control.PAPER_KFV, control.PAPER_KFI)}
    for name, a in POLE_ACTIONS.items():
        gains = actions.action_to_pole_gains(np.array(a), NOMINAL_STIFFNESS, g.ka, g.kv, g.kp)
        laws[name] = tuple(float(x) for x in gains)
    return laws


def bound_rows(scales, episodes: int) -> list[dict]:
    """any_policy_bound at each residual scale on the nominal wall and both randomized splits."""
    ood = HELD_OUT_SEED + 50_000
    splits = {
        "regulation": (False, [0]),
        "randomized": (True, range(HELD_OUT_SEED, HELD_OUT_SEED + episodes)),
        "randomized_ood": (dict(OUT_OF_RANGE), range(ood, ood + episodes)),
    }
    walls = {name: regulation_walls(*split) for name, split in splits.items()}
    duration = TASKS["regulation"].duration
    rows = []
    for sc, (name, w) in itertools.product(scales, walls.items()):
        bound = any_policy_bound(v_max=sc, duration=duration, **w)
        rows.append({"scale": sc, "scenario": name, "rms_bound_N": float(np.mean(bound))})
    return rows


def random_action_survival(
    space: Space, scale: float, frame_skip: int, task: str, episodes: int = 20, seed: int = 0
) -> int:
    """How many of ``episodes`` uniformly random-action episodes are not terminated, in ``space`` at
    ``scale`` with ``frame_skip`` control steps per action, on the nominal wall."""
    envs = ContactForceVectorEnv(
        episodes, task=task, frame_skip=frame_skip, **{space.scale_kwarg: scale}, **space.env_kwargs
    )
    envs.action_space.seed(seed)
    envs.reset(seed=seed)
    ended, terminated = np.zeros(episodes, dtype=bool), np.zeros(episodes, dtype=bool)
    while not ended.all():
        _, _, term, trunc, _ = envs.step(envs.action_space.sample())
        terminated |= term & ~ended
        ended |= term | trunc
    envs.close()
    return int((~terminated).sum())


def specs(space: Space, laws) -> list[PolicySpec]:
    """Every law at every scale and frame skip of ``space`` (labelled "space|law|scale|frame_skip"),
    and the shipped seeds of the agent that learns in it."""
    out = []
    for (name, gains), scale, skip in itertools.product(laws.items(), space.scales, space.frame_skips):
        kw = {**space.env_kwargs, space.scale_kwarg: scale, "frame_skip": skip}
        factory = lambda env, gains=gains: space.policy(env, *gains)
        label = f"{space.name}|{name}|{scale:g}|{skip}"
        params = {"policy": factory, "mode": space.env_kwargs["action_mode"], "env_kwargs": kw}
        out.append(PolicySpec(label, "object", params))
    return out + [learned_spec(d) for d in shipped_agent_dirs() if configuration_of(d.name) == space.agent]


def table_rows(rows) -> list[dict]:
    """One row per (policy, scale, frame skip, scenario): the mean RMS force error over the
    configuration's seeds and the episodes terminated (:func:`rcforce_gym.measurement.statistics.configurations`)."""
    out = []
    for c in configurations([{k: v for k, v in r.items() if k != "record"} for r in rows]):
        name = c["configuration"]
        if "|" in name:  # a clipped law: "space|law|scale|frame_skip"
            space, law, scale, skip = name.split("|")
            scale, skip = float(scale), int(skip)
        else:  # RC or a shipped agent
            space, law, scale, skip = None, name, None, None
        out.append(
            {
                "space": space,
                "policy": law,
                "scale": scale,
                "frame_skip": skip,
                "scenario": c["scenario"],
                "rms_force_error_N": c["metrics"]["rms_force_error_N"]["mean"],
                # the mean over seeds of equal episode counts, times the episodes: the count
                "terminated": round(c["metrics"]["terminated"]["mean"] * c["n_episodes"]),
                "episodes": c["n_episodes"],
            }
        )
    return out


def markdown(space: Space, table, laws, survival) -> str:
    """The space's table (one line per law, scale and frame skip; RC and the agent first) and its survival table."""
    cells: dict[tuple, dict[str, str]] = {}
    for r in table:
        shared = r["space"] is None and r["policy"] in ("reaction_compensation", space.agent)
        ours = r["space"] == space.name or shared
        if not ours:
            continue
        v = r["rms_force_error_N"]
        text = "–" if v is None else f"{v:.3g}" + (f" ✗{r['terminated']}" if r["terminated"] else "")
        cells.setdefault((r["policy"], r["scale"], r["frame_skip"]), {})[r["scenario"]] = text
    lines = [
        f"### {space.name} space: RMS force error (N)\n",
        f"| law (kfp, kfv, kfi) | s ({space.unit}) | frame_skip | " + " | ".join(TARGET_SCENARIOS) + " |",
        "|" + "---|" * (3 + len(TARGET_SCENARIOS)),
    ]
    # RC and the agent first (no scale), then the laws in the sweep's order
    for (law, scale, skip), row in sorted(cells.items(), key=lambda kv: kv[0][1] is not None):
        gains = laws.get(law)
        label = f"{law} ({gains[0]:.0f}, {gains[1]:.2f}, {gains[2]:.0f})" if gains else law
        if (scale, skip) == (space.scales[0], space.frame_skips[0]):
            label += " ·"
        lines.append(
            f"| {label} | {'–' if scale is None else f'{scale:g}'} | {skip or '–'} | "
            + " | ".join(row.get(s, "") for s in TARGET_SCENARIOS)
            + " |"
        )
    lines.append(
        f"\n· the {space.agent} agent's own space; reaction_compensation: the paper's law on its "
        f"full-range input at 1 kHz; {space.agent}: the shipped seeds' mean\n"
    )
    skips = sorted({s["frame_skip"] for s in survival}, reverse=True)
    lines += [
        (
            f"Uniformly random actions in the {space.name} space, nominal wall: episodes of 20 that survive "
            "(regulation / tracking)\n"
        ),
        f"| s ({space.unit}) | " + " | ".join(f"frame_skip {fs}" for fs in skips) + " |",
        "|---|" + "---|" * len(skips),
    ]
    for sc in space.scales:
        got = {(s["frame_skip"], s["task"]): s["survived_of_20"] for s in survival if s["scale"] == sc}
        counts = [f"{got[fs, 'regulation']} / {got[fs, 'tracking']}" for fs in skips]
        lines.append(f"| {sc:g} | " + " | ".join(counts) + " |")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--space", nargs="+", choices=list(SPACES), default=list(SPACES), help="action spaces (default: both)"
    )
    ap.add_argument(
        "--episodes", type=int, default=50, help="held-out episodes per randomized split (default: %(default)s)"
    )
    ap.add_argument(
        "--laws",
        nargs="+",
        choices=["paper", *POLE_ACTIONS],
        default=None,
        help="the gain sets to sweep (default: all six)",
    )
    ap.add_argument(
        "--out", default="benchmarks/results/replacement_ceiling", help="output folder (default: %(default)s)"
    )
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    laws = {k: v for k, v in law_gains().items() if args.laws is None or k in args.laws}
    spaces = [SPACES[name] for name in args.space]
    scenarios = target_scenarios(args.episodes)
    start = time.perf_counter()
    all_specs = [PolicySpec("reaction_compensation", "reaction_compensation")]
    all_specs += [p for sp in spaces for p in specs(sp, laws)]
    rows = run_benchmark(all_specs, scenarios)
    table = table_rows(rows)
    survival = {
        sp.name: [
            {
                "space": sp.name,
                "scale": sc,
                "frame_skip": fs,
                "task": task,
                "survived_of_20": random_action_survival(sp, sc, fs, task),
            }
            for sc, fs, task in itertools.product(
                sp.scales, sorted({10, *sp.frame_skips}, reverse=True), ("regulation", "tracking")
            )
        ]
        for sp in spaces
    }
    bounds = bound_rows(SPACES["residual"].scales, args.episodes) if "residual" in args.space else []
    push_env = {"task": "regulation", **BOUNDED_ENV_KWARGS, "residual_scale": 100.0}
    push = evaluate(PushBrake(), push_env, [0])[0].metrics["rms_force_error_N"] if bounds else None
    seconds = time.perf_counter() - start
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {
        "config": {
            "episodes": args.episodes,
            "scenarios": list(TARGET_SCENARIOS),
            "seconds": seconds,
            "laws": {k: list(v) for k, v in laws.items()},
            "spaces": {
                sp.name: {
                    "env_kwargs": sp.env_kwargs,
                    "scale_kwarg": sp.scale_kwarg,
                    "unit": sp.unit,
                    "scales": list(sp.scales),
                    "frame_skips": list(sp.frame_skips),
                    "agent": sp.agent,
                }
                for sp in spaces
            },
        },
        "versions": package_versions(),
        "rows": table,
        "random_action_survival": [s for sp in spaces for s in survival[sp.name]],
        "any_policy_bound": bounds,
        "push_brake_nominal_rms_N": push,
    }
    (out / "replacement_ceiling.json").write_text(json.dumps(doc, indent=2))
    with open(out / "replacement_ceiling.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    for sp in spaces:
        print(markdown(sp, table, laws, survival[sp.name]) + "\n")
    if bounds:
        rc = {r["scenario"]: r["rms_force_error_N"] for r in table if r["policy"] == "reaction_compensation"}
        names = ("regulation", "randomized", "randomized_ood")
        print("### residual space: no policy below this RMS force error (N), any decision rate (any_policy_bound)\n")
        print("| s (N) | " + " | ".join(names) + " |\n|---|" + "---|" * len(names))
        for sc in SPACES["residual"].scales:
            got = {r["scenario"]: r["rms_bound_N"] for r in bounds if r["scale"] == sc}
            print(f"| {sc:g} | " + " | ".join(f"{got[n]:.3g}" for n in names) + " |")
        print("| RC (achieved) | " + " | ".join(f"{rc[n]:.3g}" for n in names) + " |\n")
        print(
            f"PushBrake (told the nominal wall: push to 45 mm, brake, PI) at s = 100 N: {push:.3g} N on nominal "
            "regulation\n"
        )
    print(f"{len(rows)} episodes, the random-action runs and the bounds in {seconds:.0f} s; written to {out}/")


if __name__ == "__main__":
    main()
