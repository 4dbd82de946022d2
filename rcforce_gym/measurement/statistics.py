"""Statistics over episodes, seeds and pairs: what the tables report, computed once for every policy.

Per-episode metrics (:mod:`rcforce_gym.measurement.metrics`) aggregate per (policy, scenario); a configuration
(a training recipe's seeds) gets its mean over seeds with a percentile-bootstrap interval; each
learned configuration is paired with the analytic baselines on the same episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from rcforce_gym.measurement.metrics import HEADLINE, METRIC_NAMES
from rcforce_gym.policies import registry
from rcforce_gym.policies.baselines import CEILING
from rcforce_gym.policies.registry import BASE_SUFFIX, configuration_of


def aggregate(per_episode: Sequence[dict[str, float | None]]) -> dict[str, dict[str, float | None]]:
    """Mean, std, median, min and max of each metric over episodes (None values left out; count kept)."""
    agg = {}
    for name in METRIC_NAMES:
        vals = np.array([m[name] for m in per_episode if m.get(name) is not None], dtype=float)
        if vals.size == 0:
            agg[name] = {"mean": None, "std": None, "median": None, "min": None, "max": None, "n": 0}
        else:
            agg[name] = {
                "mean": float(vals.mean()),
                "std": float(vals.std()),
                "median": float(np.median(vals)),
                "min": float(vals.min()),
                "max": float(vals.max()),
                "n": int(vals.size),
            }
    return agg


def bootstrap_interval(values, confidence: float = 0.95, resamples: int = 2000) -> tuple[float | None, float | None]:
    """Percentile bootstrap interval of the mean (rliable's interval estimate for one task), or
    (None, None) for fewer than two values.  Deterministic: the resampling generator is seeded."""

    vals = np.asarray([v for v in values if v is not None], dtype=float)
    if vals.size < 2:
        return None, None
    if np.all(vals == vals[0]):
        return float(vals[0]), float(vals[0])
    # scipy.stats.bootstrap's percentile method, written out: its import alone (1.4 s) was most of
    # the reports' time.  The same resamples (rng.integers(0, n, (resamples, n))) and percentiles; the
    # tests hold the two within 1e-12
    rng = np.random.default_rng(0)
    means = vals[rng.integers(0, vals.size, (resamples, vals.size))].mean(axis=-1)
    tail = 50.0 * (1.0 - confidence)
    low, high = np.percentile(means, [tail, 100.0 - tail])
    return float(low), float(high)


def _two_way_resamples(seeds: int, episodes: int, resamples: int) -> tuple[np.ndarray, np.ndarray]:
    """Seed indices (resamples, seeds) and episode indices (resamples, episodes) of a two-way bootstrap
    that resamples seeds and episodes independently (the generator is seeded: deterministic)."""
    rng = np.random.default_rng(0)
    return rng.integers(0, seeds, (resamples, seeds)), rng.integers(0, episodes, (resamples, episodes))


def paired_relative_difference(
    values, reference, confidence: float = 0.95, resamples: int = 2000
) -> tuple[float, float | None, float | None]:
    """mean(values) / mean(reference) − 1 on paired episodes, with a two-way percentile bootstrap interval.

    ``values`` is (seeds, episodes): one configuration's metric, each training seed on the same
    episodes; ``reference`` is (episodes,): one policy's metric on those episodes.  Seeds and episodes
    are resampled independently (the spread over training runs and over walls), the reference with
    the episodes it shares, so the interval is paired.  Deterministic (the generator is seeded).

    Returns:
        (estimate, low, high), fractions (−0.05: 5 % below the reference); low and high are None with
        one seed and one episode.
    """
    x, y = np.asarray(values, dtype=float), np.asarray(reference, dtype=float)
    if x.ndim != 2 or y.ndim != 1 or x.shape[1] != y.shape[0] or x.size == 0:
        raise ValueError(f"values must be (seeds, episodes) and reference (episodes,), got {x.shape} and {y.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and y.mean() > 0):
        raise ValueError("paired_relative_difference needs finite values and a reference with a positive mean")
    estimate = float(x.mean() / y.mean() - 1.0)
    seeds, episodes = x.shape
    if seeds * episodes < 2:
        return estimate, None, None
    i, j = _two_way_resamples(seeds, episodes, resamples)
    ratios = x[i[:, :, None], j[:, None, :]].mean(axis=(1, 2)) / y[j].mean(axis=1) - 1.0
    tail = 50.0 * (1.0 - confidence)
    low, high = np.percentile(ratios, [tail, 100.0 - tail])
    return estimate, float(low), float(high)


def _grouped(rows: list[dict[str, Any]], key) -> dict[Any, list[dict[str, Any]]]:
    """The rows by ``key(row)``, the keys in their first row's order and each group's rows in theirs (one pass)."""
    groups: dict[Any, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(key(r), []).append(r)
    return groups


def _kind(config: str, policies: list[str]) -> str:
    """The registry's kind of a configuration, every row name of it declared: an undeclared name (a classical
    baseline's name with a seed suffix too) stops here, before any table compares it."""
    kinds = {registry.declared(p).kind for p in policies}
    if len(kinds) != 1:
        raise registry.UndeclaredPolicy(f"configuration {config!r} mixes kinds {sorted(kinds)} over {policies}")
    return kinds.pop()


def aggregates(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean, std, min, max of each metric per (policy, scenario)."""
    out = []
    for (policy, scenario), group in _grouped(rows, lambda r: (r["policy"], r["scenario"])).items():
        registry.declared(policy)  # an undeclared name is an error, not a row of its own
        out.append({"policy": policy, "env_id": group[0].get("env_id"), "scenario": scenario, "episodes": len(group),
                    "metrics": aggregate(group)})  # fmt: skip
    return out


def configurations(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (configuration, scenario): the mean over seeds of each seed's mean, its 95 % bootstrap
    interval over seeds (rliable's estimate; over episodes for a single-seed policy such as the
    analytic ones), and the median over every episode.

    A configuration groups the seeds of one training recipe; an analytic policy is its own.
    """
    out = []
    for (config, scenario), group in _grouped(rows, lambda r: (configuration_of(r["policy"]), r["scenario"])).items():
        seeds = list(dict.fromkeys(r["policy"] for r in group))
        entry = {
            "configuration": config,
            "kind": _kind(config, seeds),
            "env_id": group[0].get("env_id"),
            "scenario": scenario,
            "group": group[0]["group"],
            "seeds": seeds,
            "n_seeds": len(seeds),
            "n_episodes": len(group),
            "interval_over": "seeds" if len(seeds) > 1 else "episodes",
            "no_contact": sum(r.get("contact_time_s") is None for r in group),
            "metrics": {},
        }
        for metric in METRIC_NAMES:
            per_seed = [
                np.mean(v)
                for v in ([r[metric] for r in group if r["policy"] == s and r[metric] is not None] for s in seeds)
                if v
            ]
            every = [r[metric] for r in group if r[metric] is not None]
            samples = per_seed if len(seeds) > 1 else every
            low, high = bootstrap_interval(samples)
            entry["metrics"][metric] = {
                "mean": float(np.mean(per_seed)) if per_seed else None,
                "ci_low": low,
                "ci_high": high,
                "median": float(np.median(every)) if every else None,
                "per_seed": [float(v) for v in per_seed] if len(seeds) > 1 else None,
            }
        out.append(entry)
    return out


#: what every learned configuration is paired with, per scenario: the best classical baseline there (the lowest
#: mean of the classical baselines (:func:`rcforce_gym.policies.registry.names`) on the scenario's episodes: the strongest comparator, never a choice in the learned
#: side's favour) and its own base law (its interface with a zero action: what learning adds to the law)
BEST_CLASSICAL, BASE_LAW_ROW = "best classical", "base law"
PAIRED_BASELINES = (BEST_CLASSICAL, BASE_LAW_ROW)
#: the headroom table's top: the ceiling, the best sequence a local search found per episode
#: (:mod:`rcforce_gym.ceiling`), and who
#: closes the headroom besides the learned configurations
GAP_ANCHORS = ("adaptive_poles",)
#: the smallest gap (a fraction of the reference's mean) whose closed fraction the tables report
MIN_GAP = 0.01


def best_classical(by_policy: dict[str, dict[int, Any]], seeds=None) -> str | None:
    """The classical baseline (a declared policy of kind ``classical``) with the lowest mean metric over ``seeds`` (default: its own
    episodes) among those that have it on every one of them; None if none has."""
    best, best_mean = None, np.inf
    for name in registry.names("classical"):
        values = by_policy.get(name)
        if not values:
            continue
        keys = list(values) if seeds is None else list(seeds)
        if not keys or any(values.get(k) is None for k in keys):
            continue
        mean = float(np.mean([values[k] for k in keys]))
        if mean < best_mean:
            best, best_mean = name, mean
    return best


def _reference_of(role: str, config: str, by_policy: dict[str, dict[int, Any]]) -> str | None:
    """The policy a paired role names on one scenario: the best classical baseline, or ``config``'s base law."""
    if role == BASE_LAW_ROW:
        name = config + BASE_SUFFIX
        return name if name in by_policy else None
    metric_only = {p: {k: v[0] for k, v in runs.items()} for p, runs in by_policy.items()}
    return best_classical(metric_only)


def paired_comparisons(
    episodes: list[dict[str, Any]], learned: list[str], baselines=PAIRED_BASELINES, metric: str = "rms_force_error_N"
) -> list[dict[str, Any]]:
    """Each learned configuration against each baseline on the same episodes (scenario and env seed).

    ``baselines`` are policy names or the roles of :data:`PAIRED_BASELINES` (resolved per scenario: the best
    classical baseline there, the configuration's own base law); an entry's ``baseline`` is the policy, its
    ``role`` the role (or the name).  Per (configuration, baseline, scenario): the relative difference of the mean metric,
    mean(configuration) / mean(baseline) − 1 over the episodes that both have it defined
    (:func:`paired_relative_difference`, its interval resampling seeds and
    episodes), and in how many of the (seed, episode) pairs the configuration's value is lower (a
    pair whose learned episode ended terminated is no win: its metric covers a shorter episode;
    ``terminated`` counts them).  An episode where either side sensed no contact (metric undefined)
    is left out of the pairs.
    """
    # per scenario and policy: env seed -> (metric, terminated)
    runs: dict[str, dict[str, dict[int, tuple[Any, bool]]]] = {}
    for e in episodes:
        runs.setdefault(e["scenario"], {}).setdefault(e["policy"], {})[e["seed"]] = (e[metric], bool(e["terminated"]))
    out = []
    for config in learned:
        for baseline in baselines:
            for scenario, by_policy in runs.items():
                seeds = [p for p in by_policy if configuration_of(p) == config]
                name = _reference_of(baseline, config, by_policy) if baseline in PAIRED_BASELINES else baseline
                reference = by_policy.get(name)
                if not seeds or not reference or name == config:
                    continue
                common = [
                    seed
                    for seed, (v, _) in reference.items()
                    if v is not None and all(by_policy[p].get(seed, (None,))[0] is not None for p in seeds)
                ]
                entry = {
                    "configuration": config,
                    "baseline": name,
                    "role": baseline,
                    "scenario": scenario,
                    "metric": metric,
                    "seeds": seeds,
                    "n_episodes": len(common),
                    "relative_difference": None,
                    "ci_low": None,
                    "ci_high": None,
                    "wins": 0,
                    "pairs": 0,
                    "terminated": 0,
                }
                if common:
                    x = np.array([[by_policy[p][seed][0] for seed in common] for p in seeds])
                    y = np.array([reference[seed][0] for seed in common])
                    terminated = np.array([[by_policy[p][seed][1] for seed in common] for p in seeds])
                    estimate, low, high = paired_relative_difference(x, y)
                    entry.update(
                        relative_difference=estimate,
                        ci_low=low,
                        ci_high=high,
                        wins=int(((x < y) & ~terminated).sum()),
                        pairs=int(x.size),
                        terminated=int(terminated.sum()),
                    )
                out.append(entry)
    return out


def paired_gap_closed(values, reference, ceiling, confidence: float = 0.95, resamples: int = 2000):
    """The fraction of the gap from ``reference`` to ``ceiling`` that ``values`` close, on paired episodes:
    (mean(reference) − mean(values)) / (mean(reference) − mean(ceiling)), with a two-way percentile
    bootstrap interval (seeds and episodes resampled as in :func:`paired_relative_difference`).

    ``values`` (seeds, episodes); ``reference`` and ``ceiling`` (episodes,).  1: at the ceiling; 0: no
    better than the reference; None where the gap is below ``MIN_GAP`` of the reference's mean (a
    fraction of next to nothing says nothing).  Returns (estimate, low, high);
    low and high are None with one seed and one episode.
    """
    x, y, z = (np.asarray(a, dtype=float) for a in (values, reference, ceiling))
    if x.ndim != 2 or y.shape != (x.shape[1],) or z.shape != y.shape or x.size == 0:
        raise ValueError(f"values must be (seeds, episodes), reference and ceiling (episodes,), got {x.shape}, "
                         f"{y.shape}, {z.shape}")  # fmt: skip
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(z))):
        raise ValueError("paired_gap_closed needs finite values")
    gap = y.mean() - z.mean()
    if gap <= MIN_GAP * y.mean():
        return None, None, None
    estimate = float((y.mean() - x.mean()) / gap)
    seeds, episodes = x.shape
    if seeds * episodes < 2:
        return estimate, None, None
    i, j = _two_way_resamples(seeds, episodes, resamples)
    gaps = y[j].mean(axis=1) - z[j].mean(axis=1)
    closed = (y[j].mean(axis=1) - x[i[:, :, None], j[:, None, :]].mean(axis=(1, 2))) / np.where(gaps > 0, gaps, np.nan)
    tail = 50.0 * (1.0 - confidence)
    low, high = np.nanpercentile(closed, [tail, 100.0 - tail])
    return estimate, float(low), float(high)


def gap_closed(episodes: list[dict[str, Any]], learned: list[str], metric: str = "rms_force_error_N",
               reference: str | None = None, ceiling: str = CEILING, anchors=GAP_ANCHORS) -> list[dict[str, Any]]:  # fmt: skip
    """Per scenario, on the episodes the ceiling covers: the headroom from ``reference`` (default: the best
    classical baseline on those episodes, :func:`best_classical`) to the ceiling, their means, and the fraction
    of it that each learned configuration and each anchor closes (:func:`paired_gap_closed`) on the episodes
    where all three have the metric."""
    runs: dict[str, dict[str, dict[int, Any]]] = {}
    for e in episodes:
        runs.setdefault(e["scenario"], {}).setdefault(e["policy"], {})[e["seed"]] = e[metric]
    out = []
    for scenario, by_policy in runs.items():
        top = by_policy.get(ceiling)
        if not top:
            continue
        name = reference or best_classical(by_policy, seeds=[s for s, v in top.items() if v is not None])
        ref = by_policy.get(name) if name else None
        if not ref:
            continue
        for config in [*anchors, *learned]:
            seeds = [p for p in by_policy if configuration_of(p) == config]
            if not seeds:
                continue
            common = [s for s, v in ref.items() if v is not None and top.get(s) is not None
                      and all(by_policy[p].get(s) is not None for p in seeds)]  # fmt: skip
            entry = {"configuration": config, "scenario": scenario, "reference": name, "ceiling": ceiling,
                     "metric": metric, "n_episodes": len(common), "reference_mean": None, "ceiling_mean": None,
                     "fraction": None, "ci_low": None, "ci_high": None}  # fmt: skip
            if common:
                x = np.array([[by_policy[p][s] for s in common] for p in seeds])
                y, z = np.array([ref[s] for s in common]), np.array([top[s] for s in common])
                fraction, low, high = paired_gap_closed(x, y, z)
                entry.update(reference_mean=float(y.mean()), ceiling_mean=float(z.mean()), fraction=fraction,
                             ci_low=low, ci_high=high)  # fmt: skip
            out.append(entry)
    return out


#: RMS force error (N) a validation episode without the headline counts as
TERMINATED_RMS = 100.0


def validation_score(rows: list[dict[str, Any]]) -> dict[str, float]:
    """score: the mean headline error (``rms_error_after_contact_N``, N: a terminated episode scored to its
    nominal end, each step it did not run counting its target, one that never sensed a force its target
    throughout; an episode without the metric counts as TERMINATED_RMS); the termination rate; the mean return."""
    rms = [TERMINATED_RMS if r[HEADLINE] is None else r[HEADLINE] for r in rows]
    return {
        "score": float(np.mean(rms)),
        "terminated": float(np.mean([r["terminated"] for r in rows])),
        "episode_return": float(np.mean([r["episode_return"] for r in rows])),
    }


def terminated_cells(rows: list[dict[str, Any]], groups_left_out: Sequence[str] = ()) -> list[dict[str, Any]]:
    """Every (classical baseline, scenario) cell with a terminated episode, outside ``groups_left_out`` (the
    paper's), and for each such episode what the ``ceiling`` says of it: ``feasible`` (the ceiling's sequence
    finishes that episode: a torque sequence within the drives' limits exists, so the ✗ is the law's or its
    tuning's), ``infeasible`` (the ceiling ends it too: no sequence found finishes) or ``not covered`` (the
    ceiling does not cover the episode).  One dict per cell: policy, scenario, terminated, episodes, and the
    counts of each verdict."""
    ceiling = {(r["scenario"], r["seed"]): r for r in rows if r["policy"] == CEILING}
    cells: dict[tuple[str, str], dict[str, Any]] = {}
    for r in rows:
        if r["group"] in groups_left_out or r["policy"] == CEILING or registry.kind_of(r["policy"]) != "classical":
            continue
        cell = cells.setdefault((r["policy"], r["scenario"]), {
            "policy": r["policy"], "scenario": r["scenario"], "terminated": 0, "episodes": 0,
            "feasible": 0, "infeasible": 0, "not covered": 0,
        })  # fmt: skip
        cell["episodes"] += 1
        if not r["terminated"]:
            continue
        cell["terminated"] += 1
        bound = ceiling.get((r["scenario"], r["seed"]))
        verdict = "not covered" if bound is None else ("infeasible" if bound["terminated"] else "feasible")
        cell[verdict] += 1
    return [c for c in cells.values() if c["terminated"]]
