"""What a benchmark run writes and prints: metrics.json, metrics.csv, summary.md and the console tables."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from rcforce_gym.ceiling.cache import headroom
from rcforce_gym.config import make_config
from rcforce_gym.measurement.claims import paper_claims
from rcforce_gym.measurement.metrics import HEADLINE, METRIC_NAMES
from rcforce_gym.measurement.statistics import (
    BASE_LAW_ROW,
    BEST_CLASSICAL,
    GAP_CEILING,
    PAIRED_BASELINES,
    aggregates,
    configuration_of,
    configurations,
    gap_closed,
    paired_comparisons,
)
from rcforce_gym.protocol.scenarios import PAPER_GROUPS

#: the files every run writes (the figures beside them are drawn by :mod:`rcforce_gym.outputs.plots`)
RESULT_FILES = ("metrics.json", "metrics.csv", "summary.md")


def _json_value(value):
    """``value`` as JSON takes it: a NaN or infinity as None (null), a NumPy scalar as a Python number."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (np.floating, np.integer)):
        return _json_value(value.item())
    return value


def _learned_policies(config: dict[str, Any]) -> list[dict[str, Any]]:
    """The learned policies' specs a run recorded (``config["policies"]``; none where it records none)."""
    return [p for p in config.get("policies", []) if p["kind"] in ("learned", "object")]


def summary(rows: list[dict[str, Any]], config: dict[str, Any]) -> dict[str, Any]:
    """The JSON document of a benchmark run (no NaN anywhere)."""
    episodes = [{k: _json_value(v) for k, v in r.items() if k != "record"} for r in rows]
    ran = {configuration_of(e["policy"]) for e in episodes}
    learned = [c for c in dict.fromkeys(configuration_of(p["name"]) for p in _learned_policies(config)) if c in ran]
    # the references and the pairs are the rated benchmark's, on its headline
    rated = [e for e in episodes if e["group"] not in PAPER_GROUPS]
    return {
        "config": config,
        "metric_names": list(METRIC_NAMES),
        "episodes": episodes,
        "aggregates": aggregates(episodes),
        "configurations": configurations(episodes),
        "paired_comparisons": paired_comparisons(rated, learned, metric=HEADLINE),
        "gap_closed": gap_closed(rated, learned, metric=HEADLINE),
        "ceiling_headroom": headroom(rated),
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
        "env_id",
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
                    "env_id": _cell(a.get("env_id")),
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
                        "env_id": _cell(c.get("env_id")),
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


#: the phase table's columns: (header, metric, scale)
PHASE_COLUMNS = (
    ("headline (N)", HEADLINE, 1.0),
    ("impact RMS (N)", "impact_rms_force_error_N", 1.0),
    ("impact share (%)", "impact_share_pct", 1.0),
    ("lost share (%)", "lost_share_pct", 1.0),
    ("impact peak (N)", "impact_peak_force_N", 1.0),
    ("overshoot (%)", "overshoot_pct", 1.0),
    ("settling (s)", "settling_time_s", 1.0),
    ("hold RMS (N)", "hold_rms_force_error_N", 1.0),
    ("steady state (N)", "steady_state_error_N", 1.0),
    ("peak τ (N m)", "peak_torque_Nm", 1.0),
    ("RMS τ (N m)", "rms_torque_Nm", 1.0),
    ("at limit (%)", "torque_at_limit_fraction", 100.0),
    ("limited (%)", "clipped_fraction", 100.0),
    ("peak q̇ (rad/s)", "peak_joint_speed_rad_s", 1.0),
)
#: the rated scenarios whose phase split summary.md tabulates (the rest are in the grids)
PHASE_SCENARIOS = ("rated_regulation", "rated_tracking", "rated_randomized", "rated_randomized_ood", "rated_hardware")
PAPER_TERMINATION_TEXT = ("✗k/n: k of n episodes terminated (an unsafe force or an unstable simulation), each "
                          "scored on its record up to its end")  # fmt: skip
TERMINATION_TEXT = ("✗k/n: k of n episodes terminated (an unsafe force, a joint past the rated speed, or an unstable "
                    "simulation); the headline scores each to its nominal end, every step it did not run counting "
                    "its target force, the other metrics on the record up to its end")  # fmt: skip


def markdown_report(doc: dict[str, Any]) -> str:
    """summary.md, the README's tables regenerated by each run: the rated benchmark (its headline, the RMS
    force error after the contact sample, on every rated scenario; each configuration's split of it into
    the impact and the hold, with the effort beside; the gap, the paired comparisons, the tangential error),
    then the paper's reproduction on its ideal arm with its own metrics and claims.  Each cell: mean over
    seeds, with its 95 % interval and median where there are several seeds or episodes, and the terminated
    episodes."""
    confs = doc["configurations"]
    # the ceiling covers some episodes of a split only: its own section compares it on those
    rated = [c for c in confs if c["group"] not in PAPER_GROUPS and c["configuration"] != GAP_CEILING]
    paper = [c for c in confs if c["group"] in PAPER_GROUPS]
    lines = [*_provenance(doc.get("config", {}))]
    if rated:
        lines += [
            "## The rated benchmark",
            "",
            (
                "Every scenario but the paper's runs on the rated arm (docs/benchmark.md): Franka Research 3 joint "
                "drives (87 N m, 1000 N m/s, 2.62 rad/s, friction), a servo that knows the nominal arm only, a tool "
                "on the sensor, one tared sensor pipeline for every policy."
            ),
            "",
            (
                "Headline: the RMS force error after the contact sample (N): mean over seeds [95 % bootstrap "
                f"interval] · median over episodes; {TERMINATION_TEXT}; ⊘k/n: in k of n episodes no force was ever "
                "sensed, and each counts its target force as its error."
            ),
            "",
            *_metric_table(rated, HEADLINE, 1.0, "no contact"),
            "",
            *_phase_section(rated),
            *_ceiling_section(doc.get("ceiling_headroom", []), doc.get("config", {}).get("ceiling")),
            *_gap_section(doc.get("gap_closed", [])),
            "Effort beside the error: peak joint torque (N m), max |τ_i| over the episode, the same statistics.",
            "",
            *_metric_table(rated, "peak_torque_Nm", 1.0, "–"),
            "",
            *_interface_legend(learned_interfaces(doc)),
            *_paired_section(doc.get("paired_comparisons", [])),
        ]
    lines += [
        (
            "RMS tangential error (mm), the reference error along the wall from contact on (the whole "
            "episode where contact never came): the same statistics."
        ),
        "",
        *_metric_table([c for c in confs if c["configuration"] != GAP_CEILING], "rms_tangential_error_m", 1000.0, "–"),
        "",
    ]
    if paper:
        lines += [
            "## The paper, reproduced",
            "",
            (
                "The paper's scenarios on its ideal arm (ContactForcePaper-v0's own numbers, bit for bit): RMS force "
                f"error from the contact sample on (N), the same statistics; {PAPER_TERMINATION_TEXT}; –: not run (the "
                "sensitivity study needs a policy with a stiffness estimate)."
            ),
            "",
            *_metric_table(paper, "rms_force_error_N", 1.0, "no contact"),
            "",
            "Peak joint torque (N m) the ideal actuators gave, the same statistics.",
            "",
            *_metric_table(paper, "peak_torque_Nm", 1.0, "–"),
            "",
        ]
    lines += _claims_table(doc["paper_claims"])
    return "\n".join(lines) + "\n"


def _phase_section(confs: list[dict[str, Any]]) -> list[str]:
    """Per scenario of :data:`PHASE_SCENARIOS` that ran: one row per configuration, its headline split into
    the impact (the first 100 ms after contact) and the hold, with the effort beside (means over seeds)."""
    out = []
    for scenario in PHASE_SCENARIOS:
        rows = [c for c in confs if c["scenario"] == scenario]
        if not rows:
            continue
        rows.sort(key=lambda c: (c["metrics"]["terminated"]["mean"] or 0.0, c["metrics"][HEADLINE]["mean"] or math.inf))
        out += [
            (
                f"The phases of `{scenario}` (means; impact: after the contact sample to tc + 0.1 s; hold: after it; "
                "the shares of the headline's squared error in the impact and in the steps a terminated episode did "
                "not run; a terminated episode's overshoot, settling and steady state are those of the record it "
                "ran, its last 0.2 s; peak τ: the motor torque the drive commands, before its torque constant; "
                "✗: the fraction of episodes terminated), best first:"
            ),
            "",
            "| configuration | " + " | ".join(h for h, _, _ in PHASE_COLUMNS) + " | ✗ |",
            "|---" * (len(PHASE_COLUMNS) + 2) + "|",
        ]
        for c in rows:
            m = c["metrics"]
            cells = [
                format_number(None if m[k]["mean"] is None else scale * m[k]["mean"], 3)
                for _, k, scale in PHASE_COLUMNS
            ]
            out.append(
                f"| {c['configuration']} | " + " | ".join(cells) + f" | {format_number(m['terminated']['mean'], 2)} |"
            )
        out.append("")
    return out


def _provenance(config: dict[str, Any]) -> list[str]:
    """summary.md's title and the command, commit and versions that wrote it (none where the run
    recorded no command)."""
    if not config.get("command"):
        return []
    head = ["python"] if config["command"][0].endswith(".py") else []
    command = " ".join([*head, *config["command"]])
    versions = ", ".join(f"{k} {v}" for k, v in config.get("versions", {}).items())
    provenance = (f"Written by `{command}` at commit {config.get('git_commit') or 'unknown'} ({versions}); "
                  "the command regenerates every table.  How the benchmark runs: [benchmark.md](benchmark.md).")  # fmt: skip
    return ["# Results", "", provenance, ""]


def _statistics_text(c: dict[str, Any], metric: str, scale: float, undefined: str) -> str:
    """One configuration's ``metric`` (times ``scale``) on one scenario: mean [interval] · median, and
    the terminated (✗) and, for the force error, the contactless (⊘) episodes; ``undefined`` for no mean."""
    m = c["metrics"][metric]
    out = undefined if m["mean"] is None else format_number(scale * m["mean"], 3)
    if m["ci_low"] is not None:
        low, high, median = (format_number(scale * m[k], 3) for k in ("ci_low", "ci_high", "median"))
        out += f" [{low}, {high}] · {median}"
    ended = round(c["metrics"]["terminated"]["mean"] * c["n_episodes"])
    out += f" ✗{ended}/{c['n_episodes']}" if ended else ""
    untouched = c.get("no_contact", 0)
    return out + (f" ⊘{untouched}/{c['n_episodes']}" if untouched and metric in ("rms_force_error_N", HEADLINE) else "")


def _metric_table(confs: list[dict[str, Any]], metric: str, scale: float, undefined: str) -> list[str]:
    """A table of one row per scenario and one column per configuration of ``metric``
    (:func:`_statistics_text`), "–" where a configuration did not run a scenario."""
    names = list(dict.fromkeys(c["configuration"] for c in confs))
    cells = {(c["configuration"], c["scenario"]): c for c in confs}
    out = ["| scenario | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for scenario in dict.fromkeys(c["scenario"] for c in confs):
        row = [
            _statistics_text(cells[n, scenario], metric, scale, undefined) if (n, scenario) in cells else "–"
            for n in names
        ]
        out.append(f"| {scenario} | " + " | ".join(row) + " |")
    return out


def _scenario_grid(entries: list[dict[str, Any]], lead: list[str], lead_cells, cell) -> list[str]:
    """A table of one row per scenario and one column per configuration of ``entries``: the ``lead``
    columns first (``lead_cells(scenario)``), then ``cell(entry)`` or "–" where there is none."""
    columns = list(dict.fromkeys(e["configuration"] for e in entries))
    cells = {(e["configuration"], e["scenario"]): e for e in entries}
    out = ["| " + " | ".join(["scenario", *lead, *columns]) + " |", "|---" * (len(columns) + len(lead) + 1) + "|"]
    for scenario in dict.fromkeys(e["scenario"] for e in entries):
        row = [*lead_cells(scenario)]
        row += ["–" if cells.get((name, scenario)) is None else cell(cells[name, scenario]) for name in columns]
        out.append(f"| {scenario} | " + " | ".join(row) + " |")
    return out


def _ceiling_section(entries: list[dict[str, Any]], provenance: dict[str, Any] | None = None) -> list[str]:
    """Per scenario group the ceiling covers: its mean beside the best policy's on the same episodes and the
    headroom between them (none without a ceiling); a warning first where the cache is above a policy of the run."""
    entries = [e for e in entries if e.get("best_policy")]
    if not entries:
        return []
    out = []
    if provenance and not provenance.get("bounds_every_policy", True):
        out += [
            (
                f"**The cached ceiling is above a policy of this run on {provenance['violations']} episodes**: it was "
                "computed for other policies (or other code), so it bounds nothing here; rerun `python -m "
                "rcforce_gym.ceiling`.  The headroom below is not a headroom."
            ),
            "",
        ]
    out += [
        (
            "The `ceiling`: per episode, the best open-loop torque sequence found with the episode known (its wall, "
            "arm, actuator and sensor realization), by trajectory optimization warm-started from every evaluated "
            "policy's own realized torques (python -m rcforce_gym.ceiling; read from its cache, "
            "agents/ceiling/), so at or below every policy on every episode it covers.  Per group, on those "
            "episodes: its mean headline, the best single policy's (the lowest mean) and the per-episode best "
            "policy's, the headroom between them, in how many episodes it is below every policy (and by at least 1 "
            "%), and the share of the per-episode headroom's squared error in the impact window.  It knows what no "
            "controller does (the wall, the arm's draw, the sensor's noise, so the sample contact is sensed at) and "
            "is found by a local search: a bound on the best achievable, its headroom a lower bound."
        ),
        "",
        (
            "| group | episodes | ceiling (N) | best policy (N) | headroom | per-episode best (N) | headroom | below "
            "every policy | impact share of headroom (%) |"
        ),
        "|---" * 9 + "|",
    ]
    for e in entries:
        share = e.get("impact_share_of_headroom_pct")
        out.append(
            f"| {e['group']} | {e['episodes']} | {format_number(e['ceiling_mean_N'], 3)} | `{e['best_policy']}` "
            f"{format_number(e['best_policy_mean_N'], 3)} | {format_number(e['headroom_N'], 3)} N "
            f"({format_number(e['headroom_pct'], 3)} %) | {format_number(e['per_episode_best_mean_N'], 3)} | "
            f"{format_number(e['per_episode_headroom_N'], 3)} N ({format_number(e['per_episode_headroom_pct'], 3)} %)"
            f" | {e['improved']}/{e['episodes']} ({e.get('improved_1pct', 0)} by ≥ 1 %) | "
            f"{'–' if share is None else format_number(share, 3)} |"
        )
    return [*out, ""]


def _gap_section(gaps: list[dict[str, Any]]) -> list[str]:
    """The gap from stable_poles to the oracle per scenario and the fraction each configuration closes
    (none where no scenario has both ends)."""
    entries = [g for g in gaps if g["reference_mean"] is not None]
    if not entries:
        return []

    def ends(scenario):
        first = next(g for g in entries if g["scenario"] == scenario and g["reference_mean"] is not None)
        room = first["reference_mean"] - first["ceiling_mean"]
        return [f"`{first['reference']}` {format_number(first['reference_mean'], 3)}",
                format_number(first["ceiling_mean"], 3), str(first["n_episodes"]),
                f"{format_number(room, 3)} ({100 * room / first['reference_mean']:.0f} %)"]  # fmt: skip

    def cell(g):
        if g["fraction"] is None:
            return "no gap"
        interval = "" if g["ci_low"] is None else f" [{100 * g['ci_low']:+.0f}, {100 * g['ci_high']:+.0f}]"
        return f"{100 * g['fraction']:+.0f} %{interval}"

    return [
        (
            "The headroom from the best classical baseline (position control, the tuned laws and the adaptive anchor: "
            "the lowest mean on the episodes the ceiling covers, so it may differ from the paired tables') to the "
            "`ceiling` (per episode, the best torque sequence found with "
            "the episode known, warm-started from every policy's own: at or below every policy), on those episodes, "
            "and the fraction of it each configuration closes: (baseline − configuration) / (baseline − ceiling) "
            "of the mean headline error [95 % bootstrap interval over seeds and episodes]; 100 %: at the ceiling, "
            "0: no better than the baseline, below 0: worse; no gap: the ceiling is within 1 % of the baseline."
        ),
        "",
        *_scenario_grid(entries, ["best classical (N)", "ceiling (N)", "episodes", "headroom (N)"], ends, cell),
        "",
    ]


def _interface_legend(interfaces: dict[str, str]) -> list[str]:
    """What an action of each learned configuration sets (none without learned configurations)."""
    if not interfaces:
        return []
    return [
        "What an action of each learned configuration sets:",
        "",
        *(f"- `{name}`: {action}" for name, action in interfaces.items()),
        "",
    ]


def _paired_section(paired: list[dict[str, Any]]) -> list[str]:
    """Per baseline of :data:`PAIRED_BASELINES`: the learned configurations' paired relative difference
    of the RMS force error and their wins (none for a baseline no configuration was paired with)."""

    def cell(p):
        if p["relative_difference"] is None:
            return "no common contact"
        interval = "" if p["ci_low"] is None else f" [{100 * p['ci_low']:+.1f}, {100 * p['ci_high']:+.1f}]"
        ended = f" ✗{p['terminated']}/{p['pairs']}" if p["terminated"] else ""
        named = f" vs `{p['named']}`" if p.get("named") else ""
        return f"{100 * p['relative_difference']:+.1f} %{interval} · {p['wins']}/{p['pairs']}{ended}{named}"

    what = {
        BEST_CLASSICAL: "the best classical baseline of each scenario (the lowest mean there of position control, "
        "the laws tuned on the development split and the adaptive anchor, named in the cell: the strongest "
        "comparator on the test episodes, never a choice in the learned side's favour)",
        BASE_LAW_ROW: "its own base law (its interface with a zero action, `CONFIGURATION_base`: the paired "
        "difference is what learning adds to the law)",
    }

    out = []
    for role in PAIRED_BASELINES:
        entries = [p for p in paired if p.get("role", p["baseline"]) == role]
        if role == BEST_CLASSICAL:
            entries = [{**p, "named": p["baseline"]} for p in entries]
        if entries:
            out += [
                (
                    f"The headline error (RMS after the contact sample) of each learned configuration against "
                    f"{what.get(role, f'`{role}`')} on the same episodes: "
                    "(learned − baseline) / baseline, negative where the learned error is lower [95 % bootstrap "
                    "interval over seeds and episodes] · in how many (seed, episode) pairs the learned error is "
                    "lower (a terminated learned episode is no win; ✗k/n: k terminated); no common contact: "
                    "one side sensed none."
                ),
                "",
                *_scenario_grid(entries, [], lambda scenario: [], cell),
                "",
            ]
    return out


def _claim_figures(c: dict[str, Any]) -> tuple[str, str]:
    """A claim's paper figure and measured value as table text ("–" where there is none)."""
    paper = "–" if c["paper"] is None else f"{c['paper']:g}"
    measured = "–" if c["measured"] is None else f"{c['measured']:.4g}"
    return paper, measured


_HOLDS = {True: "yes", False: "no", None: "n/a"}


def _claims_table(claims: list[dict[str, Any]]) -> list[str]:
    """The paper's claims as a Markdown table after a blank line (none where the run checked none)."""
    if not claims:
        return []
    out = ["", "| § | claim | paper | measured | holds | detail |", "|---|---|---|---|---|---|"]
    for c in claims:
        paper, measured = _claim_figures(c)
        detail = c["detail"].replace("|", "\\|")  # a literal | would end the Markdown cell
        out.append(f"| {c['section']} | {c['claim']} | {paper} | {measured} | {_HOLDS[c['holds']]} | {detail} |")
    return out


def format_number(v: float | None, digits: int = 4) -> str:
    """``v`` to ``digits`` significant digits for a table, "–" for None."""
    return "–" if v is None else f"{v:.{digits}g}"


def print_report(doc: dict[str, Any]) -> None:
    """The configuration × scenario table (means with intervals, medians) and the paper's claims, with rich."""

    console = Console(width=max(260, Console().width))
    table = Table(
        title="ContactForce-v0 benchmark: mean over seeds [95 % bootstrap interval over seeds, or over "
        "episodes for a single policy] · median over episodes (RMS after contact: the rated benchmark's headline; "
        "RMS from contact: the paper's)",
        show_lines=False,
    )
    for col, justify in (
        ("scenario", "left"),
        ("configuration", "left"),
        ("seeds×eps", "right"),
        ("RMS after contact (N)", "right"),
        ("median", "right"),
        ("RMS from contact (N)", "right"),
        ("overshoot (%)", "right"),
        ("hold RMS (N)", "right"),
        ("RMS tangential (m)", "right"),
        ("peak torque (N m)", "right"),
        ("at limit (%)", "right"),
        ("peak q̇ (rad/s)", "right"),
        ("terminated", "right"),
    ):
        table.add_column(col, justify=justify, no_wrap=col in ("scenario", "configuration"))
    last = None
    for c in sorted(doc["configurations"], key=lambda c: (c["scenario"], c["configuration"])):
        if last is not None and c["scenario"] != last:
            table.add_section()
        last = c["scenario"]
        m = c["metrics"]
        at_limit = m["torque_at_limit_fraction"]["mean"]
        rms = m[HEADLINE]
        low, high = format_number(rms["ci_low"], 3), format_number(rms["ci_high"], 3)
        interval = "" if rms["ci_low"] is None else f" [{low}, {high}]"
        table.add_row(
            c["scenario"],
            c["configuration"],
            f"{c['n_seeds']}×{c['n_episodes'] // c['n_seeds']}",
            format_number(rms["mean"]) + interval,
            format_number(rms["median"]),
            format_number(m["rms_force_error_N"]["mean"]),
            format_number(m["overshoot_pct"]["mean"]),
            format_number(m["hold_rms_force_error_N"]["mean"]),
            format_number(m["rms_tangential_error_m"]["mean"]),
            format_number(m["peak_torque_Nm"]["mean"]),
            format_number(None if at_limit is None else 100.0 * at_limit, 3),
            format_number(m["peak_joint_speed_rad_s"]["mean"], 3),
            format_number(m["terminated"]["mean"], 2),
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
        paper, measured = _claim_figures(c)
        claims.add_row(
            c["section"],
            c["claim"],
            paper,
            measured,
            {True: "[green]yes[/]", False: "[red]no[/]"}.get(c["holds"], "n/a"),
            c["detail"],
        )
    console.print(claims)


def budget_report(fixed: float, rollouts: float, budget: Any, reports: float, figures: float,
                  workers: int = 1) -> dict[str, Any]:  # fmt: skip
    """Where a run's time went (s): the fixed cost (imports, loading the agents), the rollouts (wall time)
    and their work split into MuJoCo's stepping, the policies, the rest of the core's control steps,
    recording and metrics (summed over the ``workers`` processes that ran them side by side), the reports
    and the figures; with MuJoCo's share of that work and the control steps per wall second."""
    parts = {"mujoco_s": budget.mujoco, "policies_s": budget.policies, "core_s": budget.core,
             "recording_s": budget.recording, "metrics_s": budget.metrics, "batch_setup_s": budget.setup}  # fmt: skip
    work = sum(parts.values())
    return {
        "fixed_s": fixed,
        "rollouts_s": rollouts,
        "workers": workers,
        **parts,
        "rollouts_other_s": max(0.0, rollouts - work) if workers == 1 else None,
        "reports_s": reports,
        "figures_s": figures,
        "total_s": fixed + rollouts + reports + figures,
        "mujoco_share_of_rollouts": budget.mujoco / work if work > 0 else None,
        "control_steps": budget.control_steps,
        "control_steps_per_s": budget.control_steps / rollouts if rollouts > 0 else None,
    }


def print_budget(b: dict[str, Any]) -> None:
    """The run's budget as one table."""
    workers = b.get("workers", 1)
    title = "Where the time went (s)"
    if workers > 1:
        title += f": MuJoCo … metrics summed over the {workers} processes that ran the rollouts side by side"
    table = Table(title=title)
    for col in ("fixed", "rollouts", "MuJoCo", "policies", "core", "recording", "metrics", "reports", "figures",
                "total", "MuJoCo share", "control steps/s"):  # fmt: skip
        table.add_column(col, justify="right")
    share = b["mujoco_share_of_rollouts"]
    table.add_row(*(f"{b[k]:.1f}" for k in ("fixed_s", "rollouts_s", "mujoco_s", "policies_s", "core_s", "recording_s",
                                           "metrics_s", "reports_s", "figures_s", "total_s")),
                  "–" if share is None else f"{100 * share:.0f} %",
                  "–" if b["control_steps_per_s"] is None else f"{b['control_steps_per_s']:,.0f}")  # fmt: skip
    Console(width=max(120, Console().width)).print(table)
