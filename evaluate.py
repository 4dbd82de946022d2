"""Evaluate every policy, analytic and learned, on the same scenarios, seeds and metrics.

    python evaluate.py                      # all baselines + shipped agents, all scenarios
    python evaluate.py --quick --out tmp    # a 30-second version
    python evaluate.py --model runs/sac_gains_regulation_rand_s0 --scenarios randomized

Writes to --out: metrics.json (config, versions, one record per policy, scenario and episode,
aggregates, the paper's claims), metrics.csv and the PNG figures; prints the table and claims.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict
from pathlib import Path

from evaluation.plots import plot_all
from evaluation.policies import baseline_specs, learned_spec, shipped_agent_dirs
from evaluation.provenance import git_commit, package_versions
from evaluation.report import print_report, summary, write_outputs
from evaluation.runner import run_benchmark
from evaluation.scenarios import GROUPS, default_scenarios
from evaluation.statistics import configuration_of


def writable_folder(path: Path) -> str | None:
    """Why the results cannot go to ``path`` (a folder made if missing), or None if they can."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        return f"cannot write there ({err.strerror or err})"
    return None


def portable(spec: dict) -> dict:
    """A policy spec for metrics.json: a model path relative to the repository (or just the agent's
    name when it lies outside), so that no machine's absolute paths are saved."""
    params = dict(spec.get("params", {}))
    if "path" in params:
        path = Path(params["path"]).resolve()
        try:
            params["path"] = str(path.relative_to(Path(__file__).resolve().parent))
        except ValueError:
            params["path"] = path.name
    return {**spec, "params": params}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Benchmark analytic and learned force controllers on ContactForce-v0.")
    ap.add_argument(
        "--policies",
        nargs="*",
        default=None,
        help="policy names to run; a configuration's name (ppo_gains) runs every seed of it "
        "(default: every baseline and every shipped agent)",
    )
    ap.add_argument("--scenarios", nargs="*", default=None, choices=GROUPS, help="scenario groups (default: all)")
    ap.add_argument("--episodes", type=int, default=50, help="held-out episodes of each randomized split (default: 50)")
    ap.add_argument(
        "--model",
        action="append",
        default=[],
        metavar="PATH",
        help="an SB3 model (.zip, VecNormalize stats beside it) or a train.py run folder; repeatable",
    )
    ap.add_argument("--out", default="results", help="output folder (default: results)")
    ap.add_argument("--quick", action="store_true", help="4 randomized episodes, 4 sensitivity cases")
    ap.add_argument(
        "--nthread", type=int, default=None, help="threads of MuJoCo's batch executor (default: every core)"
    )
    ap.add_argument("--no-plots", action="store_true", help="skip the figures")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.nthread is not None and args.nthread < 1:
        ap.error(f"--nthread must be >= 1, got {args.nthread}")
    out = Path(args.out)
    problem = writable_folder(out)
    if problem:
        ap.error(f"--out {args.out}: {problem}")

    episodes = 4 if args.quick else args.episodes

    def chosen(name: str) -> bool:
        """Whether --policies asks for this policy, by its name or its configuration's (all its seeds)."""
        return args.policies is None or name in args.policies or configuration_of(name) in args.policies

    specs = baseline_specs()
    shipped_dirs = shipped_agent_dirs()
    if args.policies:
        agents = {p.name for p in shipped_dirs}
        known = {s.name for s in specs} | agents | {configuration_of(a) for a in agents}
        unknown = set(args.policies) - known
        if unknown:
            ap.error(f"unknown --policies {sorted(unknown)}; available: {sorted(known)}")
        specs = [s for s in specs if chosen(s.name)]
    # the --model files first (a bad path fails before anything else loads), then only the shipped
    # agents that will run
    shipped = [p for p in shipped_dirs if chosen(p.name)]
    try:
        models = [learned_spec(p) for p in args.model]
        specs += [learned_spec(p) for p in shipped]
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    specs += models  # a --model always runs, beside the policies chosen
    scenarios = [
        s for s in default_scenarios(episodes, quick=args.quick) if args.scenarios is None or s.group in args.scenarios
    ]

    rows = run_benchmark(specs, scenarios, nthread=args.nthread)
    config = {
        "command": sys.argv if argv is None else ["evaluate.py", *argv],
        "git_commit": git_commit(),
        "policies": [portable(asdict(s)) for s in specs],
        "scenarios": [asdict(s) for s in scenarios],
        "episodes": episodes,
        "quick": args.quick,
        "versions": package_versions(),
    }
    doc = summary(rows, config)
    write_outputs(doc, out)
    run_dirs = [*shipped, *(p for p in map(Path, args.model) if p.is_dir())]
    figures = [] if args.no_plots else plot_all(rows, out, run_dirs, doc["paired_comparisons"])
    print_report(doc)
    print(
        f"wrote {out / 'metrics.json'}, {out / 'metrics.csv'}, {out / 'summary.md'}"
        + "".join(f", {f}" for f in figures)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
