"""The ceiling's cache (``agents/ceiling/``) and what the evaluation reads of it: :func:`ceiling_rows` (the covered
episodes' rows) and :func:`headroom` (per scenario group, the best policy against the ceiling); the files the
command writes (:func:`write_cache`)."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import rcforce_gym.agents
from rcforce_gym.measurement.metrics import HEADLINE, ROW_KEYS
from rcforce_gym.policies.baselines import CEILING
from rcforce_gym.protocol.scenarios import GROUPS, Scenario

if TYPE_CHECKING:
    from rcforce_gym.ceiling.bound import EpisodeCeiling

#: the cache's file of each covered episode's best torque sequence (one array per "scenario/seed", N m)
TORQUES_FILE = "torques.npz"
#: where the cache lives: agents/ceiling (data files beside the shipped agents)
CACHE = Path(rcforce_gym.agents.__file__).parent / "ceiling"
#: the policy name of the told law's closed-loop rows (told.csv): the ceiling's told family run as a causal
#: controller told the episode, its parameters the episode's CMA-ES best; a reference, as the ceiling
TOLD = "told_closed_loop"
#: what each stage found, as a ceiling row carries it beside the evaluation's keys: the start the local
#: refinement took and its headline, the best evaluated policy and its headline, the told law's search, its
#: closed-loop refinement, each local refinement stage's best so far (N; empty: the stage did not run), whether
#: the ceiling is below every policy, and what it took (refinement stages, open-loop replays, closed-loop runs)
CEILING_KEYS = ("warm_start", "warm_start_headline_N", "best_policy", "best_policy_headline_N", "told_headline_N",
                "told_refined_headline_N", "impact_headline_N", "hold_headline_N", "improved", "iterations", "rollouts", "told_runs")  # fmt: skip
#: the prefix of the told law's parameters' columns in told.csv (beside the evaluation's keys)
TOLD_PREFIX = "told_"
#: the evaluated policies' metrics policies.csv keeps beside their headline (and its replay's)
POLICY_METRICS = ("terminated", "impact_rms_force_error_N", "hold_rms_force_error_N", "impact_share_pct",
                  "lost_share_pct", "contact_time_s")  # fmt: skip


# --- what the evaluation reads ------------------------------------------------------------------------
def _cell(value: Any) -> Any:
    return "" if value is None else value


def _parse(key: str, value: str) -> Any:
    if key in ("policy", "env_id", "scenario", "group", "warm_start", "best_policy"):
        return value
    if value == "":
        return None
    if key in ("seed", "iterations", "rollouts", "told_runs"):
        return int(value)
    return float(value)


def read_csv(path: str | Path) -> list[dict[str, Any]]:
    """A cache table's rows, typed (an empty cell is None)."""
    with open(path, newline="") as fh:
        return [{k: _parse(k, v) for k, v in row.items()} for row in csv.DictReader(fh)]


def ceiling_rows(scenarios: Iterable[Scenario], path: str | Path | None = None) -> list[dict[str, Any]]:
    """The cached ceiling rows (``agents/ceiling/ceiling.csv``, or ``path``) of the episodes of ``scenarios`` that
    the cache covers, matched by scenario name and seed, in the scenarios' order; [] without a cache.  Each row
    has the evaluation's keys (policy ``ceiling``) and the optimizer's figures."""
    path = Path(path) if path is not None else CACHE / "ceiling.csv"
    if not path.exists():
        return []
    cached = {(r["scenario"], r["seed"]): r for r in read_csv(path)}
    # a scenario whose arguments changed since the cache was written is not the episode it covers
    meta = path.parent / "ceiling.json"
    written = json.loads(meta.read_text()).get("scenario_kwargs", {}) if meta.exists() else {}
    same = {s.name: written.get(s.name) == kwargs_text(s.env_kwargs) for s in scenarios}
    return [cached[(s.name, int(seed))] for s in scenarios for seed in s.seeds
            if (s.name, int(seed)) in cached and same[s.name]]  # fmt: skip


def told_rows(scenarios: Iterable[Scenario], path: str | Path | None = None) -> list[dict[str, Any]]:
    """The cached told-law rows (``agents/ceiling/told.csv``, or ``path``; policy :data:`TOLD`, kind "reference":
    the ceiling's told family run closed loop, causal, told the episode, its parameters the episode's CMA-ES
    best) of the episodes of ``scenarios`` the cache covers, as :func:`ceiling_rows` matches them: what knowing
    the episode buys a feedback controller.  Each row has the evaluation's keys and the law's parameters."""
    path = Path(path) if path is not None else CACHE / "told.csv"
    return ceiling_rows(scenarios, path)


def told_reference(rows: Iterable[dict[str, Any]], metric: str = HEADLINE) -> list[dict[str, Any]]:
    """Per scenario group of the told rows (:func:`told_rows`): how many episodes, the mean ``metric`` (N) and how
    many terminated."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(r["group"], []).append(r)
    return [{"group": g, "episodes": len(rs), "mean_N": float(np.mean([r[metric] for r in rs])),
             "terminated": int(sum(bool(r["terminated"]) for r in rs))} for g, rs in groups.items()]  # fmt: skip


def kwargs_text(env_kwargs: dict[str, Any]) -> str:
    """A scenario's arguments as the cache records them (sorted JSON)."""
    return json.dumps(env_kwargs, sort_keys=True, default=str)


def headroom(rows: Iterable[dict[str, Any]], metric: str = HEADLINE) -> list[dict[str, Any]]:
    """Per scenario group, over the episodes the ceiling covers (its rows among ``rows``, policy ``ceiling``): how
    many (``episodes``), the ceiling's mean ``metric`` (``ceiling_mean_N``), the best policy's (``best_policy``,
    ``best_policy_mean_N``: the lowest mean among the policies that have the metric on every one of those
    episodes) and the per-episode best policy's mean (``per_episode_best_mean_N``), the headroom, best − ceiling,
    in N and in % of the best (``headroom_N``, ``headroom_pct``, ``per_episode_headroom_N``,
    ``per_episode_headroom_pct``), in how many episodes the ceiling is below every policy (``improved``), and the
    share of the per-episode headroom's squared error in the impact window (``impact_share_of_headroom_pct``:
    Σ (best's − ceiling's) impact squared error / Σ (best's − ceiling's) squared error, from the rows'
    ``impact_share_pct``; for the headline only)."""
    rows = list(rows)
    covered: dict[str, dict[tuple[str, int], dict[str, Any]]] = {}
    for r in rows:
        if r["policy"] == CEILING and r.get(metric) is not None:
            covered.setdefault(r["group"], {})[(r["scenario"], int(r["seed"]))] = r
    out = []
    for group, ceiling in covered.items():
        per_policy: dict[str, dict[tuple[str, int], dict[str, Any]]] = {}
        for r in rows:
            key = (r["scenario"], int(r["seed"]))
            if r["policy"] != CEILING and r["group"] == group and key in ceiling and r.get(metric) is not None:
                per_policy.setdefault(r["policy"], {})[key] = r
        complete = {p: v for p, v in per_policy.items() if len(v) == len(ceiling)}
        mean = float(np.mean([float(r[metric]) for r in ceiling.values()]))
        entry: dict[str, Any] = {"group": group, "episodes": len(ceiling), "ceiling_mean_N": mean}
        if not complete:
            out.append(entry)
            continue
        means = {p: float(np.mean([float(r[metric]) for r in v.values()])) for p, v in complete.items()}
        best = min(means, key=lambda p: (means[p], p))
        tops = {k: min((v[k] for v in complete.values()), key=lambda r: float(r[metric])) for k in ceiling}
        per_episode = float(np.mean([float(r[metric]) for r in tops.values()]))
        entry.update(best_policy=best, best_policy_mean_N=means[best], per_episode_best_mean_N=per_episode,
                     headroom_N=means[best] - mean, headroom_pct=_percent(means[best] - mean, means[best]),
                     per_episode_headroom_N=per_episode - mean,
                     per_episode_headroom_pct=_percent(per_episode - mean, per_episode),
                     improved=sum(float(ceiling[k][metric]) < float(tops[k][metric]) for k in ceiling),
                     improved_1pct=sum(float(ceiling[k][metric]) < 0.99 * float(tops[k][metric]) for k in ceiling))  # fmt: skip
        pairs = [(ceiling[k], tops[k]) for k in ceiling]
        if metric == HEADLINE and all(r.get("impact_share_pct") is not None for pair in pairs for r in pair):
            squared = [(float(t[metric]) ** 2, float(c[metric]) ** 2) for c, t in pairs]
            impact = [(float(t[metric]) ** 2 * t["impact_share_pct"], float(c[metric]) ** 2 * c["impact_share_pct"])
                      for c, t in pairs]  # fmt: skip
            total = sum(b - c for b, c in squared)
            entry["impact_share_of_headroom_pct"] = sum(b - c for b, c in impact) / total if total > 0 else None
        out.append(entry)
    order = {g: i for i, g in enumerate(GROUPS)}
    return sorted(out, key=lambda e: order.get(e["group"], len(order)))


def _percent(part: float, whole: float) -> float | None:
    return 100.0 * part / whole if whole > 0 else None


# --- the files the command writes --------------------------------------------------------------------
def write_cache(out: Path, results: Sequence[EpisodeCeiling], provenance: dict[str, Any]) -> None:
    """ceiling.csv, policies.csv, told.csv, ceiling.json and torques.npz under ``out`` (no NaN: a missing value
    is an empty cell, or null)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [r.row for r in results]
    _write_csv(out / "ceiling.csv", [*ROW_KEYS, *CEILING_KEYS], rows)
    policy_keys = ("policy", "scenario", "group", "seed", HEADLINE, "replayed_" + HEADLINE, *POLICY_METRICS)
    _write_csv(out / "policies.csv", policy_keys, [p for r in results for p in r.policies])
    told_keys = [k for k in (results[0].told if results else {}) if k.startswith(TOLD_PREFIX)]
    _write_csv(out / "told.csv", [*ROW_KEYS, *told_keys], [r.told for r in results])
    (out / "ceiling.json").write_text(json.dumps(provenance, indent=2, allow_nan=False) + "\n")
    # each episode's best sequence, its realized motor torques (control steps × 2, N m, within the drives' limits):
    # anyone can replay it and find its headline
    np.savez_compressed(out / TORQUES_FILE, **{f"{r.row['scenario']}/{r.row['seed']}": r.torques for r in results})


def _write_csv(path: Path, keys: Sequence[str], rows: Iterable[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(keys), extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in rows:
            for k in keys:
                v = r.get(k)
                if isinstance(v, float) and not math.isfinite(v):
                    raise ValueError(f"{path.name}: {k} of {r.get('policy')} on {r.get('scenario')} is {v}")
            w.writerow({k: _cell(r.get(k)) for k in keys})
