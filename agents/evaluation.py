"""The benchmark: every policy on the same scenarios and seeds, the same metrics, the paper's claims.

``evaluate.py`` is a thin command line over :func:`run_benchmark`.  Policies are described by
:class:`PolicySpec`; scenarios by :class:`Scenario`.  Every episode goes through
:func:`rcforce_gym.rollout.evaluate_batch` (one vector env holds all the episodes of the policies
that act through the same interface on the same scenario settings, each policy predicting on its
slice of the batch) and :func:`rcforce_gym.metrics.episode_metrics`, whatever the policy.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rcforce_gym.arguments import SCENARIO_ARGUMENTS
from rcforce_gym.config import make_config
from rcforce_gym.metrics import METRIC_NAMES, aggregate, bootstrap_interval, paired_relative_difference

from .analytic import (
    ENV_KWARGS,
    NOMINAL_STIFFNESS,
    STABLE_POLES_ENV_KWARGS,
    Parallel,
    PositionOnly,
    ReactionCompensation,
    StablePoles,
)
from .classic import Admittance, Hybrid, Impedance

CLASSIC = {"impedance": Impedance, "admittance": Admittance, "hybrid": Hybrid}

#: K̂e errors of the sensitivity scenario (paper §3.4), as fractions of the true 150 N/m
SENSITIVITY_ERRORS = (-0.4, -0.3, -0.2, -0.1, 0.1, 0.2, 0.3, 0.4)
QUICK_SENSITIVITY_ERRORS = (-0.4, -0.1, 0.1, 0.4)
#: held-out seeds of the randomized benchmark (training uses seeds below 100 000)
HELD_OUT_SEED = 1_000_000
#: out-of-range split: walls stiffer and further than the training ranges (50–600 N/m, 1.1–1.25 m)
OUT_OF_RANGE = {"wall_stiffness": (600.0, 900.0), "wall_position": (1.25, 1.3)}
#: torque-limited scenario: a 100 N m actuator (the paper's RC peaks near 6300 N m at the impact)
TORQUE_LIMIT = 100.0
#: the realistic sensor and control rate of the ``sensor`` scenario, each a representative value:
REALISTIC_SENSOR = {
    # the external-control rate of common industrial arm interfaces (Universal Robots' RTDE runs
    # at 500 Hz on the e-Series; KUKA's RSI at 250 Hz, Franka's FCI at 1 kHz)
    "control_frequency": 500.0,
    # one control cycle between the F/T sensor's sample and the controller (bus latency)
    "sensor_delay": 1,
    # the anti-noise low-pass of the sensor's electronics, of the order of 100 Hz–1 kHz
    "force_filter_hz": 200.0,
    # white noise of about the resolution of a small 6-axis F/T sensor (hundredths of a newton)
    "force_noise_std": 0.05,
    # the offset left after taring by drift, about 0.1 % of a 20 N full scale
    "force_bias": (0.02, -0.01),
}
#: the §3.2–3.3 claims are checked on the paper's scenarios and again with realistic actuators and sensors
CLAIM_VARIANTS = (
    ("", "regulation", "tracking"),
    ("100 N m torque limit", "torque_limited_regulation", "torque_limited_tracking"),
    ("realistic sensor and 500 Hz loop", "sensor_regulation", "sensor_tracking"),
)
#: scenarios whose per-step records are kept for the plots
PLOTTED_GROUPS = ("regulation", "tracking", "sensitivity", "tilted")
#: wall tilts (rad) of the tilted scenario (issue 12): the controllers are not told the normal
TILT_ANGLES = (-0.4, -0.2, 0.2, 0.4)
#: every scenario group of the default benchmark
GROUPS = ("regulation", "tracking", "sensitivity", "randomized", "randomized_ood", "torque_limited", "sensor", "tilted")
#: scenario arguments that may differ between the envs of one batched core (given as per-env
#: reset options; the rest must be equal within a core)
PER_ENV_OPTIONS = ("task", "torque_limit", "wall_normal_angle")
#: the env arguments that make a scenario (the rest of a policy's env arguments are its interface)
SCENARIO_KWARGS = SCENARIO_ARGUMENTS


@dataclass(frozen=True)
class PolicySpec:
    """How to build a policy.

    Attributes:
        name: label in tables, files and plots.
        kind: "position_only", "parallel", "reaction_compensation", "stable_poles", "impedance",
            "admittance", "hybrid", "learned" or "object".
        params: constructor arguments (analytic), {"path": run folder or model file, "mode",
            "name", "env_kwargs"} (learned) or {"policy", "mode", "env_kwargs"} (object).
    """

    name: str
    kind: str
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def learned(self) -> bool:
        """A learned agent: from disk ("learned") or in memory ("object", params["policy"])."""
        return self.kind in ("learned", "object")

    @property
    def has_stiffness_estimate(self) -> bool:
        """True for policies whose force law uses K̂e (RC, the stable-poles law, gains-mode learned agents)."""
        if self.kind in ("reaction_compensation", "stable_poles"):
            return True
        return self.learned and self.params.get("mode") == "gains"

    @property
    def estimate_in_env(self) -> bool:
        """K̂e goes in the env's reset options (the env applies the law), not to the policy (RC)."""
        return self.has_stiffness_estimate and self.kind != "reaction_compensation"


@dataclass(frozen=True)
class Scenario:
    """One evaluation setting.

    Attributes:
        name: e.g. "regulation", "sensitivity_-40", "randomized".
        group: one of ``GROUPS``.
        env_kwargs: environment arguments (task, randomize, torque limit, sensor, ...).
        seeds: one episode per seed.
        stiffness_error: K̂e = 150 (1 + error) for the policies that have an estimate; None = nominal.
    """

    name: str
    group: str
    env_kwargs: dict[str, Any]
    seeds: tuple[int, ...]
    stiffness_error: float | None = None


def baseline_specs() -> list[PolicySpec]:
    """The analytic controllers with their default (paper or tuned) gains: the paper's three
    (position only, parallel, reaction compensation), RC's law by stable pole placement
    (:class:`agents.analytic.StablePoles`, the base of the shipped corrections) and the classic
    impedance, admittance and hybrid laws (:mod:`agents.classic`)."""
    return [
        PolicySpec("position_only", "position_only"),
        PolicySpec("parallel", "parallel"),
        PolicySpec("reaction_compensation", "reaction_compensation"),
        PolicySpec("stable_poles", "stable_poles"),
        PolicySpec("impedance", "impedance"),
        PolicySpec("admittance", "admittance"),
        PolicySpec("hybrid", "hybrid"),
    ]


#: agents loaded in this process, by path and the files' modification times (a load costs
#: about 0.6 s; a predict keeps its frame stack in the state it returns, not in the object, so
#: one object serves every batch)
_LOADED: dict[tuple, Any] = {}


def _load(path: str | Path, name: str | None):
    from .learned import LearnedPolicy, load_agent

    path = Path(path).resolve()
    files = sorted(path.iterdir()) if path.is_dir() else [path]
    key = (str(path), tuple((f.name, f.stat().st_mtime_ns) for f in files if f.is_file()))
    if key not in _LOADED:
        _LOADED[key] = load_agent(path)
    agent = _LOADED[key]
    if name is None or name == agent.name:
        return agent
    return LearnedPolicy(
        agent.model, agent.obs_normalizer, agent.env_kwargs(), name=name, frame_stack=agent.frame_stack
    )  # another label, one model


def learned_spec(path: str | Path, name: str | None = None) -> PolicySpec:
    """A spec for a saved agent (a run folder or an SB3 model file)."""
    agent = _load(path, name)  # fails early, naming the file, if it cannot be loaded
    params = {"path": str(path), "mode": agent.action_mode, "name": agent.name, "env_kwargs": agent.env_kwargs()}
    return PolicySpec(agent.name, "learned", params)


def shipped_agent_dirs() -> list[Path]:
    """Run folders of the agents that ship with the repository (``agents/trained/*``)."""
    root = Path(__file__).parent / "trained"
    return sorted(p for p in root.iterdir() if p.is_dir() and (p / "agent.json").exists()) if root.exists() else []


def default_scenarios(episodes: int = 10, quick: bool = False) -> list[Scenario]:
    """Regulation, tracking, stiffness sensitivity, randomized (held-out), out-of-range,
    torque-limited and realistic-sensor scenarios."""
    errors = QUICK_SENSITIVITY_ERRORS if quick else SENSITIVITY_ERRORS
    held_out = tuple(range(HELD_OUT_SEED, HELD_OUT_SEED + episodes))
    ood = tuple(range(HELD_OUT_SEED + 50_000, HELD_OUT_SEED + 50_000 + episodes))
    scenarios = [
        Scenario("regulation", "regulation", {"task": "regulation"}, (0,)),
        Scenario("tracking", "tracking", {"task": "tracking"}, (0,)),
        *(Scenario(f"sensitivity_{round(100 * e):+d}", "sensitivity", {"task": "regulation"}, (0,), e) for e in errors),
        Scenario("randomized", "randomized", {"task": "regulation", "randomize": True}, held_out),
        Scenario("randomized_ood", "randomized_ood", {"task": "regulation", "randomize": dict(OUT_OF_RANGE)}, ood),
    ]
    for task in ("regulation", "tracking"):
        scenarios.append(
            Scenario(f"torque_limited_{task}", "torque_limited", {"task": task, "torque_limit": TORQUE_LIMIT}, (0,))
        )
        scenarios.append(Scenario(f"sensor_{task}", "sensor", {"task": task, **REALISTIC_SENSOR}, (0,)))
        for angle in TILT_ANGLES:
            scenarios.append(
                Scenario(f"tilted_{task}_{angle:+.1f}", "tilted", {"task": task, "wall_normal_angle": angle}, (0,))
            )
    return scenarios


def _stiffness_estimate(scenario: Scenario) -> float:
    return NOMINAL_STIFFNESS * (1.0 + (scenario.stiffness_error or 0.0))


def _env_kwargs(spec: PolicySpec, scenario: Scenario) -> dict[str, Any]:
    """The scenario's arguments with the policy's interface: its action mode, frame skip and the like.

    A learned agent keeps its decision period: at another control rate its frame skip scales.
    """
    kwargs = dict(scenario.env_kwargs)
    if not spec.learned:
        kwargs.update(STABLE_POLES_ENV_KWARGS if spec.kind == "stable_poles" else ENV_KWARGS)
        return kwargs
    interface = {k: v for k, v in spec.params["env_kwargs"].items() if k not in SCENARIO_KWARGS or k not in kwargs}
    trained_rate = float(interface.pop("control_frequency", 1000.0))
    if "frame_skip" in interface:
        rate = float(kwargs.get("control_frequency", 1000.0))
        interface["frame_skip"] = max(1, round(interface["frame_skip"] * rate / trained_rate))
    kwargs.update(interface)
    return kwargs


def _policy_factory(spec: PolicySpec, stiffness_estimate: float):
    """A callable env -> policy (analytic), or the loaded agent (learned, loaded once per process: ``_LOADED``)."""
    if spec.kind == "position_only":
        return lambda env: PositionOnly(env, **spec.params)
    if spec.kind == "parallel":
        return lambda env: Parallel(env, **spec.params)
    if spec.kind == "reaction_compensation":
        return lambda env: ReactionCompensation(env, **{"stiffness_estimate": stiffness_estimate, **spec.params})
    if spec.kind == "stable_poles":
        return lambda env: StablePoles(env, **spec.params)
    if spec.kind in CLASSIC:
        return lambda env: CLASSIC[spec.kind](env, **spec.params)
    if spec.kind == "object":
        return spec.params["policy"]
    if spec.kind == "learned":
        return _load(spec.params["path"], spec.params.get("name"))
    raise ValueError(f"unknown policy kind {spec.kind!r}")


def jobs_for(specs: list[PolicySpec], scenarios: list[Scenario]) -> list[tuple[PolicySpec, Scenario]]:
    """Every (policy, scenario) pair; sensitivity only for the policies with a stiffness estimate."""
    return [(p, s) for p in specs for s in scenarios if s.group != "sensitivity" or p.has_stiffness_estimate]


def run_benchmark(specs, scenarios, nthread: int | None = None, progress: bool = True) -> list[dict[str, Any]]:
    """Run every job in batches and return its rows (metrics per episode) in a fixed order.

    Jobs whose environments share every argument (the scenario's and the policy's interface) run in
    one batched rollout; K̂e of a gains-mode agent goes in its episodes' reset options.
    """
    from tqdm import tqdm

    from rcforce_gym.rollout import BatchMember, evaluate_batch

    jobs = jobs_for(specs, scenarios)
    groups: dict[str, list[int]] = {}
    per_job: list[dict[str, Any]] = []
    for j, (spec, scenario) in enumerate(jobs):
        kwargs = _env_kwargs(spec, scenario)
        # the task and the torque limit vary per env within one batch (reset options)
        per_job.append({k: kwargs.pop(k) for k in PER_ENV_OPTIONS if k in kwargs})
        groups.setdefault(json.dumps(kwargs, sort_keys=True), []).append(j)
    bar = tqdm(total=sum(len(s.seeds) for _, s in jobs), desc="episodes", unit="ep", disable=not progress)
    results: list[list | None] = [None] * len(jobs)
    for key, members in groups.items():
        batch = []
        for j in members:
            spec, scenario = jobs[j]
            khat = _stiffness_estimate(scenario)
            options = dict(per_job[j])
            if spec.estimate_in_env:
                options["stiffness_estimate"] = khat
            batch.append(BatchMember(_policy_factory(spec, khat), scenario.seeds, options or None))
        for j, res in zip(members, evaluate_batch(json.loads(key), batch, nthread=nthread, progress=bar.update)):
            results[j] = res
    bar.close()
    rows = []
    for (spec, scenario), episode_results in zip(jobs, results):
        khat = _stiffness_estimate(scenario)
        for res in episode_results:
            row = {
                "policy": spec.name,
                "scenario": scenario.name,
                "group": scenario.group,
                "seed": res.seed,
                "stiffness_estimate": khat if spec.has_stiffness_estimate else None,
                "episode_return": res.episode_return,
                **res.metrics,
            }
            if scenario.group in PLOTTED_GROUPS:
                row["record"] = res.record
            rows.append(row)
    return rows


# --- summaries -----------------------------------------------------------------------------------
def aggregates(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean, std, min, max of each metric per (policy, scenario)."""
    out = []
    keys = list(dict.fromkeys((r["policy"], r["scenario"]) for r in rows))
    for policy, scenario in keys:
        group = [r for r in rows if r["policy"] == policy and r["scenario"] == scenario]
        out.append({"policy": policy, "scenario": scenario, "episodes": len(group), "metrics": aggregate(group)})
    return out


def _find(aggs, policy, scenario, metric, stat="mean"):
    for a in aggs:
        if a["policy"] == policy and a["scenario"] == scenario:
            return a["metrics"][metric][stat]
    return None


def _record(rows, policy, scenario):
    for r in rows:
        if r["policy"] == policy and r["scenario"] == scenario and "record" in r:
            return r["record"]
    return None


def paper_claims(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each claim of the paper's §3: the paper's figure, the measured one, whether it holds."""
    aggs = aggregates(rows)
    claims = []

    def terminated(policy, scenario):
        return bool(_find(aggs, policy, scenario, "terminated") or 0.0)

    def failure(policy, scenario) -> str:
        """Why a claim has no measurement: the episode ended unstable, or no contact was sensed."""
        what = "ended terminated" if terminated(policy, scenario) else "never sensed contact"
        return f"{policy.replace('_', ' ')}'s episode {what}"

    for label, regulation, tracking in CLAIM_VARIANTS:
        where = "" if not label else f" ({label})"
        if _find(aggs, "parallel", regulation, "terminated") is not None:
            for section, claim, metric, paper, unit in (
                (
                    "3.2",
                    "overshoot reduced by 47 % ((A - B)/A, A parallel, B reaction compensation)",
                    "overshoot_pct",
                    0.47,
                    "%",
                ),
                ("3.2", "force error one second after contact reduced by 6 %", "force_error_1s_N", 0.06, "N"),
            ):
                a, b = (
                    _find(aggs, "parallel", regulation, metric),
                    _find(aggs, "reaction_compensation", regulation, metric),
                )
                if terminated("reaction_compensation", regulation) or b is None or a in (None, 0):
                    claims.append(
                        {
                            "section": section,
                            "claim": claim + where,
                            "paper": paper,
                            "measured": None,
                            "detail": failure("reaction_compensation", regulation),
                            "holds": False,
                        }
                    )
                    continue
                red = (a - b) / a
                claims.append(
                    {
                        "section": section,
                        "claim": claim + where,
                        "paper": paper,
                        "measured": red,
                        "detail": f"A = {a:.4g} {unit}, B = {b:.4g} {unit}",
                        "holds": bool(red >= paper),
                    }
                )
        a = _find(aggs, "parallel", tracking, "rms_force_error_N")
        b = _find(aggs, "reaction_compensation", tracking, "rms_force_error_N")
        if a is not None:
            claim = "reaction compensation tracks the force better than parallel (Figs. 5, 6)" + where
            if terminated("reaction_compensation", tracking) or b is None:
                claims.append(
                    {
                        "section": "3.3",
                        "claim": claim,
                        "paper": None,
                        "measured": None,
                        "detail": failure("reaction_compensation", tracking),
                        "holds": False,
                    }
                )
            else:
                claims.append(
                    {
                        "section": "3.3",
                        "claim": claim,
                        "paper": None,
                        "measured": (a - b) / a,
                        "detail": f"RMS force error: parallel {a:.3f} N, RC {b:.3f} N",
                        "holds": bool(b < a),
                    }
                )

    nominal = _record(rows, "reaction_compensation", "regulation")
    sens = {r["scenario"]: r for r in rows if r["policy"] == "reaction_compensation" and r["group"] == "sensitivity"}
    small = [s for s in sens.values() if abs(s["stiffness_estimate"] / NOMINAL_STIFFNESS - 1) < 0.2 - 1e-9]
    if nominal is not None and small:
        fd = float(np.max(nominal["force_desired"]))
        dev = max(float(np.max(np.abs(s["record"]["force"] - nominal["force"]))) for s in small)
        claims.append(
            {
                "section": "3.4",
                "claim": "below 20 % stiffness error the difference in the force trajectory is too small to record",
                "paper": None,
                "measured": dev,
                "detail": f"largest |f - f_nominal| over the episode: {dev:.3f} N "
                f"({100 * dev / fd:.2f} % of fd; 'too small' taken as under 1 %)",
                "holds": bool(dev < 0.01 * fd),
            }
        )
    at40 = [s for s in sens.values() if abs(abs(s["stiffness_estimate"] / NOMINAL_STIFFNESS - 1) - 0.4) < 1e-9]
    if at40:
        worst = max(s["overshoot_pct"] for s in at40)
        detail = ", ".join(f"{s['scenario']}: {s['overshoot_pct']:.1f} %" for s in at40)
        claims.append(
            {
                "section": "3.4",
                "claim": "at 40 % stiffness error the overshoot does not exceed 15 %",
                "paper": 15.0,
                "measured": worst,
                "detail": detail,
                "holds": bool(worst <= 15.0),
            }
        )
    tilted = [r for r in rows if r["policy"] == "reaction_compensation" and r["group"] == "tilted"]
    if tilted:
        worst_force = max(
            abs(r["steady_state_error_pct"] or math.inf) if not r["terminated"] else math.inf for r in tilted
        )
        tangential = {r["scenario"]: r["rms_tangential_error_m"] for r in tilted}
        straight = {
            task: _find(aggs, "reaction_compensation", task, "rms_tangential_error_m")
            for task in ("regulation", "tracking")
        }
        worst_tan = max(tangential.values())
        ratio = max(v / (straight[k.split("_")[1]] or math.inf) for k, v in tangential.items())
        claims.append(
            {
                "section": "3",
                "claim": "RC controls the force along the constrained direction without being told it "
                "(walls tilted ±0.2, ±0.4 rad: normal force within 1 % in steady state)",
                "paper": None,
                "measured": worst_force,
                "detail": f"largest steady-state error {worst_force:.3g} % of fd",
                "holds": bool(worst_force < 1.0),
            }
        )
        claims.append(
            {
                "section": "3",
                "claim": "... and the position along the unconstrained direction (tangential error "
                "within twice the paper's wall's)",
                "paper": None,
                "measured": ratio,
                "detail": f"RMS tangential error up to {1000 * worst_tan:.1f} mm, {ratio:.1f} x the untilted wall's: "
                "σ per world axis puts the force damping kfv K̂e on the tangent once the force has a y component",
                "holds": bool(ratio <= 2.0),
            }
        )
    nominal_settle = _find(aggs, "reaction_compensation", "regulation", "settling_time_s")
    for sign, label in ((-1, "underestimated"), (1, "overestimated")):
        seq = sorted(
            (abs(s["stiffness_estimate"] / NOMINAL_STIFFNESS - 1), s["settling_time_s"])
            for s in sens.values()
            if np.sign(s["stiffness_estimate"] / NOMINAL_STIFFNESS - 1) == sign
        )
        if nominal_settle is None or len(seq) < 2 or any(t is None for _, t in seq):
            continue
        times = [nominal_settle] + [t for _, t in seq]
        # non-increasing within one 1 ms control step, the resolution of the settling time
        faster = all(b_ <= a_ + 1e-3 + 1e-9 for a_, b_ in itertools.pairwise(times))
        detail = ", ".join([f"0 %: {nominal_settle:.3f} s"] + [f"{100 * e:.0f} %: {t:.3f} s" for e, t in seq])
        claims.append(
            {
                "section": "3.4",
                "claim": f"convergence is faster as the stiffness error grows (K̂e {label}; 1 ms tolerance)",
                "paper": None,
                "measured": times[-1] - times[0],
                "detail": f"settling times {detail}",
                "holds": bool(faster),
            }
        )
    return claims


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (np.floating, np.integer)):
        return _clean(value.item())
    return value


def configuration_of(policy: str) -> str:
    """A learned agent's configuration: its name without the seed suffix ("ppo_gains_all_s2" → "ppo_gains_all")."""
    return re.sub(r"_s\d+$", "", policy)


def configurations(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (configuration, scenario): the mean over seeds of each seed's mean, its 95 % bootstrap
    interval over seeds (rliable's estimate; over episodes for a single-seed policy such as the
    analytic ones), and the median over every episode.

    A configuration groups the seeds of one training recipe; an analytic policy is its own.
    """
    out = []
    keys = list(dict.fromkeys((configuration_of(r["policy"]), r["scenario"]) for r in rows))
    for config, scenario in keys:
        group = [r for r in rows if configuration_of(r["policy"]) == config and r["scenario"] == scenario]
        seeds = list(dict.fromkeys(r["policy"] for r in group))
        entry = {
            "configuration": config,
            "scenario": scenario,
            "group": group[0]["group"],
            "seeds": seeds,
            "n_seeds": len(seeds),
            "n_episodes": len(group),
            "interval_over": "seeds" if len(seeds) > 1 else "episodes",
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


def _learned_policies(config: dict[str, Any]) -> list[dict[str, Any]]:
    """The learned policies' specs a run recorded (``config["policies"]``; none where it records none)."""
    return [p for p in config.get("policies", []) if p["kind"] in ("learned", "object")]


#: the analytic policies every learned configuration is paired with: the paper's law, and the fixed
#: fastest law of the stability-aware box (the law the `poles` corrections are added to, no learning)
PAIRED_BASELINES = ("reaction_compensation", "stable_poles")


def paired_comparisons(
    episodes: list[dict[str, Any]], learned: list[str], baselines=PAIRED_BASELINES, metric: str = "rms_force_error_N"
) -> list[dict[str, Any]]:
    """Each learned configuration against each baseline on the same episodes (scenario and env seed).

    Per (configuration, baseline, scenario): the relative difference of the mean metric,
    mean(configuration) / mean(baseline) − 1 over the episodes that both have it defined
    (:func:`rcforce_gym.metrics.paired_relative_difference`, its interval resampling seeds and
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
                reference = by_policy.get(baseline)
                if not seeds or not reference or baseline == config:
                    continue
                common = [
                    seed
                    for seed, (v, _) in reference.items()
                    if v is not None and all(by_policy[p].get(seed, (None,))[0] is not None for p in seeds)
                ]
                entry = {
                    "configuration": config,
                    "baseline": baseline,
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


def summary(rows: list[dict[str, Any]], config: dict[str, Any]) -> dict[str, Any]:
    """The JSON document of a benchmark run (no NaN anywhere)."""
    episodes = [{k: _clean(v) for k, v in r.items() if k != "record"} for r in rows]
    ran = {configuration_of(e["policy"]) for e in episodes}
    learned = [c for c in dict.fromkeys(configuration_of(p["name"]) for p in _learned_policies(config)) if c in ran]
    return {
        "config": config,
        "metric_names": list(METRIC_NAMES),
        "episodes": episodes,
        "aggregates": aggregates(episodes),
        "configurations": configurations(episodes),
        "paired_comparisons": paired_comparisons(episodes, learned),
        "paper_claims": paper_claims(rows),
    }


def _cell(v):
    return "" if v is None else v


def write_outputs(doc: dict[str, Any], out: Path) -> None:
    """metrics.json (the whole document), metrics.csv (one row per episode, per seed (its mean
    over episodes) and per configuration (mean over seeds, interval bounds, median)) and
    summary.md (:func:`markdown_report`)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(doc, indent=2, allow_nan=False))
    (out / "summary.md").write_text(markdown_report(doc))
    cols = [
        "configuration",
        "policy",
        "scenario",
        "group",
        "seed",
        "episodes",
        "stiffness_estimate",
        "episode_return",
        *METRIC_NAMES,
    ]
    with open(out / "metrics.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["row", *cols], extrasaction="ignore")
        w.writeheader()
        for e in doc["episodes"]:
            w.writerow(
                {
                    "row": "episode",
                    "configuration": configuration_of(e["policy"]),
                    "episodes": 1,
                    **{k: _cell(e.get(k)) for k in cols if k not in ("configuration", "episodes")},
                }
            )
        for a in doc["aggregates"]:
            w.writerow(
                {
                    "row": "seed_mean",
                    "configuration": configuration_of(a["policy"]),
                    "policy": a["policy"],
                    "scenario": a["scenario"],
                    "episodes": a["episodes"],
                    **{m: _cell(a["metrics"][m]["mean"]) for m in METRIC_NAMES},
                }
            )
        for c in doc["configurations"]:
            for stat in ("mean", "ci_low", "ci_high", "median"):
                w.writerow(
                    {
                        "row": f"configuration_{stat}",
                        "configuration": c["configuration"],
                        "scenario": c["scenario"],
                        "group": c["group"],
                        "episodes": c["n_episodes"],
                        **{m: _cell(c["metrics"][m][stat]) for m in METRIC_NAMES},
                    }
                )


def learned_interfaces(doc: dict[str, Any]) -> dict[str, str]:
    """Each learned configuration's action, in one line (:meth:`rcforce_gym.config.EnvConfig.action_summary`),
    from the policies the run recorded: whether it tunes, corrects or replaces the force law."""
    out: dict[str, str] = {}
    for p in _learned_policies(doc.get("config", {})):
        kwargs = {"action_mode": p["params"]["mode"], **(p["params"].get("env_kwargs") or {})}
        out.setdefault(configuration_of(p["name"]), make_config(**kwargs).action_summary())
    return out


def markdown_report(doc: dict[str, Any]) -> str:
    """summary.md: the RMS force error of every configuration on every scenario (mean over seeds,
    with its 95 % interval and median where there are several seeds or episodes, and the
    terminated episodes), the RMS tangential error the same way (what a law trades for its force
    error), and the paper's claims: the README's tables, regenerated by each run."""
    confs = doc["configurations"]
    names = list(dict.fromkeys(c["configuration"] for c in confs))
    scenarios = list(dict.fromkeys(c["scenario"] for c in confs))
    cell = {(c["configuration"], c["scenario"]): c for c in confs}

    def text(c, metric: str, scale: float, undefined: str) -> str:
        m = c["metrics"][metric]
        out = undefined if m["mean"] is None else _fmt(scale * m["mean"], 3)
        if m["ci_low"] is not None:
            out += (
                f" [{_fmt(scale * m['ci_low'], 3)}, {_fmt(scale * m['ci_high'], 3)}] · {_fmt(scale * m['median'], 3)}"
            )
        ended = round(c["metrics"]["terminated"]["mean"] * c["n_episodes"])
        return out + (f" ✗{ended}/{c['n_episodes']}" if ended else "")

    def paired_table(entries: list[dict[str, Any]]) -> list[str]:
        learned = list(dict.fromkeys(p["configuration"] for p in entries))
        cells = {(p["configuration"], p["scenario"]): p for p in entries}
        out = ["| scenario | " + " | ".join(learned) + " |", "|---" * (len(learned) + 1) + "|"]
        for scenario in dict.fromkeys(p["scenario"] for p in entries):
            row = []
            for name in learned:
                p = cells.get((name, scenario))
                if p is None:
                    row.append("–")
                elif p["relative_difference"] is None:
                    row.append("no common contact")
                else:
                    interval = "" if p["ci_low"] is None else f" [{100 * p['ci_low']:+.1f}, {100 * p['ci_high']:+.1f}]"
                    ended = f" ✗{p['terminated']}/{p['pairs']}" if p["terminated"] else ""
                    row.append(f"{100 * p['relative_difference']:+.1f} %{interval} · {p['wins']}/{p['pairs']}{ended}")
            out.append(f"| {scenario} | " + " | ".join(row) + " |")
        return out

    def table(metric: str, scale: float, undefined: str) -> list[str]:
        out = ["| scenario | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
        for scenario in scenarios:
            out.append(
                f"| {scenario} | "
                + " | ".join(
                    text(cell[n, scenario], metric, scale, undefined) if (n, scenario) in cell else "–" for n in names
                )
                + " |"
            )
        return out

    interfaces = learned_interfaces(doc)
    legend = (
        [
            "What an action of each learned configuration sets:",
            "",
            *(f"- `{name}`: {action}" for name, action in interfaces.items()),
            "",
        ]
        if interfaces
        else []
    )
    paired = []
    for baseline in PAIRED_BASELINES:
        entries = [p for p in doc.get("paired_comparisons", []) if p["baseline"] == baseline]
        if entries:
            paired += [
                (
                    f"RMS force error of each learned configuration against `{baseline}` on the same episodes: "
                    "(learned − baseline) / baseline, negative where the learned error is lower [95 % bootstrap "
                    "interval over seeds and episodes] · in how many (seed, episode) pairs the learned error is "
                    "lower (a terminated learned episode is no win; ✗k/n: k terminated); no common contact: "
                    "one side sensed none."
                ),
                "",
                *paired_table(entries),
                "",
            ]
    lines = [
        (
            "RMS force error (N): mean over seeds [95 % bootstrap interval] · median over episodes; "
            "✗k/n: k of n episodes terminated (unsafe force or unstable); no contact: no force was "
            "sensed, so the force metrics are undefined; –: not run (the sensitivity study needs a "
            "policy with a stiffness estimate)."
        ),
        "",
        *table("rms_force_error_N", 1.0, "no contact"),
        "",
        *legend,
        *paired,
        (
            "RMS tangential error (mm), the reference error along the wall from contact on (the whole "
            "episode where contact never came): the same statistics."
        ),
        "",
        *table("rms_tangential_error_m", 1000.0, "–"),
    ]
    if doc["paper_claims"]:
        lines += ["", "| § | claim | paper | measured | holds | detail |", "|---|---|---|---|---|---|"]
        for c in doc["paper_claims"]:
            paper = "–" if c["paper"] is None else f"{c['paper']:g}"
            measured = "–" if c["measured"] is None else f"{c['measured']:.4g}"
            detail = c["detail"].replace("|", "\\|")  # a literal | would end the Markdown cell
            lines.append(
                f"| {c['section']} | {c['claim']} | {paper} | {measured} | {'yes' if c['holds'] else 'no'} | {detail} |"
            )
    return "\n".join(lines) + "\n"


def _fmt(v, digits: int = 4) -> str:
    return "–" if v is None else f"{v:.{digits}g}"


def print_report(doc: dict[str, Any]) -> None:
    """The configuration × scenario table (means with intervals, medians) and the paper's claims, with rich."""
    from rich.console import Console
    from rich.table import Table

    console = Console(width=max(200, Console().width))
    table = Table(
        title="ContactForce-v0 benchmark: mean over seeds [95 % bootstrap interval over seeds, or over "
        "episodes for a single policy] · median over episodes",
        show_lines=False,
    )
    for col, justify in (
        ("scenario", "left"),
        ("configuration", "left"),
        ("seeds×eps", "right"),
        ("RMS force error (N)", "right"),
        ("median", "right"),
        ("overshoot (%)", "right"),
        ("|ef| at tc+1 s (N)", "right"),
        ("RMS tangential (m)", "right"),
        ("peak torque (N m)", "right"),
        ("terminated", "right"),
    ):
        table.add_column(col, justify=justify, no_wrap=col in ("scenario", "configuration"))
    last = None
    for c in sorted(doc["configurations"], key=lambda c: (c["scenario"], c["configuration"])):
        if last is not None and c["scenario"] != last:
            table.add_section()
        last = c["scenario"]
        m = c["metrics"]
        rms = m["rms_force_error_N"]
        interval = "" if rms["ci_low"] is None else f" [{_fmt(rms['ci_low'], 3)}, {_fmt(rms['ci_high'], 3)}]"
        table.add_row(
            c["scenario"],
            c["configuration"],
            f"{c['n_seeds']}×{c['n_episodes'] // c['n_seeds']}",
            _fmt(rms["mean"]) + interval,
            _fmt(rms["median"]),
            _fmt(m["overshoot_pct"]["mean"]),
            _fmt(m["force_error_1s_N"]["mean"]),
            _fmt(m["rms_tangential_error_m"]["mean"]),
            _fmt(m["peak_torque_Nm"]["mean"]),
            _fmt(m["terminated"]["mean"], 2),
        )
    console.print(table)
    for name, action in learned_interfaces(doc).items():
        console.print(f"[bold]{name}[/]: {action}", highlight=False)
    if not doc["paper_claims"]:  # a scenario outside the paper's section 3 (train.py's comparison)
        return
    claims = Table(title="The paper's claims (§3)")
    for col in ("§", "claim", "paper", "measured", "holds", "detail"):
        claims.add_column(col)
    for c in doc["paper_claims"]:
        paper = "–" if c["paper"] is None else f"{c['paper']:g}"
        measured = "–" if c["measured"] is None else f"{c['measured']:.4g}"
        claims.add_row(
            c["section"], c["claim"], paper, measured, "[green]yes[/]" if c["holds"] else "[red]no[/]", c["detail"]
        )
    console.print(claims)


def compare_on_scenario(run: str | Path, env_kwargs: dict[str, Any], seeds) -> dict[str, Any]:
    """A trained agent beside the analytic baselines on one scenario (the end of ``train.py``), with
    its action's one-line summary and its paired comparisons with RC and ``stable_poles``."""
    specs = [*baseline_specs(), learned_spec(run)]
    scenario = Scenario("training_scenario", "training", dict(env_kwargs), tuple(int(s) for s in seeds))
    rows = run_benchmark(specs, [scenario])
    # the specs without the model's path (no machine's absolute path in the run's evaluation.json)
    policies = [
        {"name": s.name, "kind": s.kind, "params": {k: v for k, v in s.params.items() if k != "path"}} for s in specs
    ]
    doc = summary(rows, {"scenario": env_kwargs, "seeds": list(scenario.seeds), "policies": policies})
    print_report(doc)
    return doc
