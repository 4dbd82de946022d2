"""Evaluate every policy, analytic and learned, on the same scenarios, seeds and metrics.

``rcforce-evaluate`` once the package is installed (``python -m rcforce_gym.evaluation``, or
``python evaluate.py`` in a checkout: the same ``main``):

    rcforce-evaluate                      # the headline benchmark: every policy on the ranking scenarios
    rcforce-evaluate --full               # everything: the paper's whole section 3, every tilt
    rcforce-evaluate --quick --out tmp    # a smoke run: one episode per scenario
    rcforce-evaluate --model runs/ppo_gains_all_s0 --scenarios randomized

Every argument is checked before anything loads.  The results are written into a fresh folder
that replaces --out at the end (so no figure of an older run survives beside new metrics):
metrics.json (config, versions, one record per policy, scenario and episode, aggregates, the
paper's claims), metrics.csv, summary.md and the PNG figures; the tables and claims are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

import rcforce_gym.agents
import rcforce_gym.evaluation
from rcforce_gym.ceiling.cache import CACHE, CEILING, ceiling_rows, told_reference, told_rows
from rcforce_gym.folders import publish, writable
from rcforce_gym.measurement.metrics import HEADLINE
from rcforce_gym.outputs.console import print_summary
from rcforce_gym.outputs.report import RESULT_FILES, budget_report, summary, write_outputs
from rcforce_gym.physics import default_threads
from rcforce_gym.policies.registry import BASE_SUFFIX, configuration_of
from rcforce_gym.policies.specs import base_law_specs, baseline_specs, learned_spec, shipped_agent_dirs
from rcforce_gym.protocol.scenarios import GROUPS, benchmark_scenarios
from rcforce_gym.provenance import git_commit, package_versions
from rcforce_gym.running.rollout import BUDGET
from rcforce_gym.running.runner import run_benchmark

#: where model paths are recorded from: the repository root in a checkout, site-packages/rcforce_gym
#: in a wheel (a shipped agent is agents/trained/NAME in both)
ROOT = Path(rcforce_gym.agents.__file__).resolve().parent.parent


def portable(spec: dict) -> dict:
    """A policy spec for metrics.json: a model path relative to the repository (or just the agent's
    name when it lies outside), so that no machine's absolute paths are saved."""
    params = dict(spec.get("params", {}))
    if "path" in params:
        path = Path(params["path"]).resolve()
        try:
            params["path"] = str(path.relative_to(ROOT))
        except ValueError:
            params["path"] = path.name
    return {**spec, "params": params}


def command_head(argv0: str) -> list[str]:
    """How this process was started, without the machine's paths: the console script's or the script's
    name, or ``python -m rcforce_gym.evaluation``."""
    name = Path(argv0).name
    return ["-m", "rcforce_gym.evaluation"] if name == "__main__.py" else [name]


def replaceable(out: Path) -> str | None:
    """Why ``out`` cannot be replaced by a new run's folder, or None: it must be missing, empty or an
    earlier run's folder (it holds metrics.json), and its parent writable."""
    if out.exists():
        if not out.is_dir():
            return "it is a file"
        if any(out.iterdir()) and not (out / "metrics.json").exists():
            return "it holds files that are not an evaluate.py run; choose a new or empty folder"
    return writable(out.parent if out.exists() else out)


def ceiling_provenance(rows: list[dict]) -> dict:
    """What a run read of the ceiling's cache: its commit and date, the episodes it covers, and whether it is at or
    below every policy of this run on each of them (a policy changed since the cache was written breaks that)."""
    meta = json.loads((CACHE / "ceiling.json").read_text()) if (CACHE / "ceiling.json").exists() else {}
    best: dict[tuple, float] = {}
    for r in rows:
        if r["policy"] != CEILING and r[HEADLINE] is not None:
            key = (r["scenario"], r["seed"])
            best[key] = min(best.get(key, float("inf")), r[HEADLINE])
    ceiling = [r for r in rows if r["policy"] == CEILING]
    # the replay of a policy's torques reproduces its headline exactly; 1e-9 N is the print's precision
    violations = sum(1 for r in ceiling if r[HEADLINE] > best.get((r["scenario"], r["seed"]), float("inf")) + 1e-9)
    return {"cache": "agents/ceiling", "git_commit": meta.get("git_commit"), "written": meta.get("date"),
            "episodes": len(ceiling), "bounds_every_policy": violations == 0, "violations": violations}  # fmt: skip


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description="Benchmark analytic and learned force controllers on ContactForce-v0.")
    ap.add_argument("--policies", nargs="*", default=None,
                    help="policy names to run; a configuration's name (ppo_gains) runs every seed of it "
                    "(default: every baseline, every shipped agent, each correction's base law, CONFIGURATION_base, "
                    "and the cached ceiling)")  # fmt: skip
    ap.add_argument("--scenarios", nargs="*", default=None, choices=GROUPS, help="scenario groups (default: all)")
    ap.add_argument("--episodes", type=int, default=50, help="held-out episodes of each randomized split (default: 50)")
    ap.add_argument("--model", action="append", default=[], metavar="PATH",
                    help="an agent folder (train.py's run folder), or an SB3 zip with --trust-pickle; repeatable")  # fmt: skip
    ap.add_argument("--trust-pickle", action="store_true",
                    help="open --model SB3 zips with SB3's loader, which unpickles them: only for files you trust")  # fmt: skip
    ap.add_argument("--out", default="results", help="output folder, replaced at the end (default: results)")
    content = ap.add_mutually_exclusive_group()
    content.add_argument("--full", action="store_true",
                         help="every scenario: the whole sensitivity sweep and every tilt (the docs' complete results)")  # fmt: skip
    content.add_argument("--quick", action="store_true", help="a smoke run: the default's scenarios, one episode each")
    ap.add_argument("--workers", type=int, default=None,
                    help="processes that run the batches side by side (default: one per core; the results are the "
                         "same bit for bit at any count)")  # fmt: skip
    ap.add_argument(
        "--nthread",
        type=int,
        default=None,
        help="threads of MuJoCo's batch executor in each worker (default: the cores over the workers)",
    )
    ap.add_argument("--no-plots", action="store_true", help="skip the figures")
    return ap


def _parse(ap: argparse.ArgumentParser, argv) -> argparse.Namespace:
    """The arguments, each checked (argparse's error, exit 2, at the first bad one)."""
    args = ap.parse_args(argv)
    for name, value in (("episodes", args.episodes), ("nthread", args.nthread), ("workers", args.workers)):
        if value is not None and value < 1:
            ap.error(f"--{name} must be >= 1, got {value}")
    problem = replaceable(Path(args.out))
    if problem:
        ap.error(f"--out {args.out}: {problem}")
    return args


class _Refused(Exception):
    """A --model that cannot run: its message goes to stderr and the command exits 2."""


def _chooser(args: argparse.Namespace):
    def chosen(name: str) -> bool:
        """Whether --policies asks for this policy, by its name or its configuration's (all its seeds)."""
        return args.policies is None or name in args.policies or configuration_of(name) in args.policies

    return chosen


def _specs(ap: argparse.ArgumentParser, args: argparse.Namespace) -> tuple[list, list[Path]]:
    """The policies that run (the baselines and shipped agents chosen, every --model, each learned correction's
    base law) and the shipped agents' folders among them; raises :class:`_Refused` for a --model that cannot."""
    for model in args.model:
        if not Path(model).exists():
            raise _Refused(f"error: --model {model} does not exist")
    chosen = _chooser(args)
    specs = baseline_specs()
    shipped_dirs = shipped_agent_dirs()
    if args.policies:
        agents = {p.name for p in shipped_dirs}
        configs = {configuration_of(a) for a in agents}
        known = {s.name for s in specs} | agents | configs | {c + BASE_SUFFIX for c in configs} | {CEILING}
        unknown = set(args.policies) - known
        if unknown:
            ap.error(f"unknown --policies {sorted(unknown)}; available: {sorted(known)}")
        specs = [s for s in specs if chosen(s.name)]
    # the --model files first (a bad one fails before anything else loads), then the shipped agents that run (a
    # smoke run: each configuration's first seed, unless --policies names more)
    shipped = [p for p in shipped_dirs if chosen(p.name)]
    if args.quick and not args.policies:
        shipped = list({configuration_of(p.name): p for p in reversed(shipped)}.values())[::-1]
    try:
        models = [learned_spec(p, trust_pickle=args.trust_pickle) for p in args.model]
        specs += [learned_spec(p) for p in shipped]
    except ImportError as err:  # an SB3 zip on a core install
        raise _Refused(f"error: opening an SB3 zip needs the train extra ({err.name} is not installed): "
                       'pip install torch==2.13.0 && pip install "rcforce_gym[train]"') from err  # fmt: skip
    except (FileNotFoundError, ValueError) as err:
        raise _Refused(f"error: {err}") from err
    specs += models  # a --model always runs, beside the policies chosen
    # each learned correction's base law (its interface, a zero action): beside its agents, or asked for by name
    learned = [s for s in specs if s.learned]
    named = [learned_spec(p) for p in shipped_dirs if p not in shipped and args.policies
             and configuration_of(p.name) + BASE_SUFFIX in args.policies]  # fmt: skip
    return specs + base_law_specs([*learned, *named]), shipped


def _config(args, argv, specs, scenarios, workers: int, rows: list[dict]) -> dict:
    """The run's configuration for metrics.json: its command, commit, policies, scenarios, versions, ceiling."""
    ceiling = any(r["policy"] == CEILING for r in rows)
    return {
        "command": [*command_head(sys.argv[0]), *sys.argv[1:]] if argv is None else ["evaluate.py", *argv],
        "git_commit": git_commit(),
        "policies": [portable(asdict(s)) for s in specs],
        "scenarios": [asdict(s) for s in scenarios],
        "episodes": max(len(s.seeds) for s in scenarios) if scenarios else 0,
        "content": "full" if args.full else "quick" if args.quick else "headline",
        "quick": args.quick,
        "workers": workers,
        "versions": package_versions(),
        "ceiling": ceiling_provenance(rows) if ceiling else None,
    }


def _write(args, rows: list[dict], config: dict, shipped: list[Path], work: Path) -> tuple[dict, list[Path], float]:
    """metrics.json, metrics.csv, summary.md and the figures into ``work``: the document, the figures' paths and
    the seconds the reports took."""
    began = time.perf_counter()
    doc = summary(rows, config)
    write_outputs(doc, work)
    reports = time.perf_counter() - began
    # the training curves come from the agents' own files, the same in every run: a smoke run skips them
    run_dirs = [] if args.quick else [*shipped, *(p for p in map(Path, args.model) if p.is_dir())]
    figures = []
    if not args.no_plots:
        # matplotlib takes 0.6 s to import: only a run that draws needs it
        from rcforce_gym.outputs.plots import plot_all

        # the ceiling has no record to draw and covers some episodes of a split only: its tables compare it
        drawn = [r for r in rows if r["policy"] != CEILING]
        # a smoke run draws each figure once: the README's force figures, not their every-configuration twins
        figures = plot_all(drawn, work, run_dirs, doc["paired_comparisons"], doc["gap_closed"],
                           workers=config["workers"], every_configuration=not args.quick)  # fmt: skip
    return doc, figures, reports


def main(argv=None) -> int:
    ap = _parser()
    args = _parse(ap, argv)
    try:
        specs, shipped = _specs(ap, args)
    except _Refused as err:
        print(err, file=sys.stderr)
        return 2
    level = "full" if args.full else "quick" if args.quick else "headline"
    scenarios = [s for s in benchmark_scenarios(level, args.episodes) if args.scenarios is None or s.group in args.scenarios]  # fmt: skip

    fixed = time.perf_counter() - rcforce_gym.evaluation.STARTED
    BUDGET.__init__()
    began = time.perf_counter()
    workers = default_threads() if args.workers is None else args.workers
    rows = run_benchmark(specs, scenarios, nthread=args.nthread, workers=workers)
    rollouts = time.perf_counter() - began
    # the ceiling from its cache (python -m rcforce_gym.ceiling), one row per covered episode
    rows += ceiling_rows(scenarios) if _chooser(args)(CEILING) else []
    config = _config(args, argv, specs, scenarios, workers, rows)
    if config["ceiling"]:  # the told family run closed loop: what knowing the episode buys a feedback controller
        config["ceiling"]["told_closed_loop"] = told_reference(told_rows(scenarios))
    if config["ceiling"] and not config["ceiling"]["bounds_every_policy"]:
        print(f"warning: the cached ceiling is above a policy of this run on {config['ceiling']['violations']} "
              "episodes (a policy changed since it was computed): rerun python -m rcforce_gym.ceiling",
              file=sys.stderr)  # fmt: skip
    out = Path(args.out)
    work = out.parent / f".{out.name}.partial-{os.getpid()}"
    began = time.perf_counter()
    doc, figures, reports = _write(args, rows, config, shipped, work)
    budget = budget_report(fixed, rollouts, BUDGET, reports, time.perf_counter() - began - reports, workers)
    (work / "budget.json").write_text(json.dumps(budget, indent=2) + "\n")
    publish(work, out)  # an earlier run's folder (replaceable checked it) is replaced whole
    written = [out / name for name in (*RESULT_FILES, "budget.json")] + [out / f.name for f in figures]
    print_summary(doc, budget, out, written)
    return 0
