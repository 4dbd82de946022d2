"""What a benchmark run prints: a summary that fits a terminal (rich's own width; the full tables are in
summary.md): the headline per configuration on the rated scenarios, the paper's claims, the files, the time."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from rcforce_gym.measurement.metrics import HEADLINE
from rcforce_gym.outputs.markdown import PHASE_SCENARIOS
from rcforce_gym.outputs.text import also_named, claim_figures, format_number, learned_interfaces, shared_laws
from rcforce_gym.policies.baselines import CEILING
from rcforce_gym.protocol.scenarios import PAPER_GROUPS

#: most scenario columns of the headline table where none of :data:`PHASE_SCENARIOS` ran (train.py's comparison)
MAX_COLUMNS = 5
#: the short headers of the rated scenarios' columns
SHORT = {"rated_regulation": "regulation", "rated_tracking": "tracking", "rated_randomized": "randomized",
         "rated_randomized_ood": "OOD", "rated_hardware": "hardware"}  # fmt: skip
_HOLDS = {True: "[green]yes[/]", False: "[red]no[/]", None: "n/a"}


def _columns(confs: list[dict[str, Any]]) -> list[str]:
    """The scenarios the headline table shows: the rated ones summary.md splits into phases, or else the first
    :data:`MAX_COLUMNS` scenarios outside the paper's that ran."""
    ran = list(dict.fromkeys(c["scenario"] for c in confs if c["group"] not in PAPER_GROUPS))
    return [s for s in PHASE_SCENARIOS if s in ran] or ran[:MAX_COLUMNS]


def _headline_cell(c: dict[str, Any] | None) -> str:
    """A configuration's mean headline on one scenario (N, 3 digits) with its terminated episodes (✗k/n)."""
    if c is None:
        return "–"
    ended = round((c["metrics"]["terminated"]["mean"] or 0.0) * c["n_episodes"])
    return format_number(c["metrics"][HEADLINE]["mean"], 3) + (f" ✗{ended}/{c['n_episodes']}" if ended else "")


def headline_table(doc: dict[str, Any]) -> Table | None:
    """One row per distinct configuration (a base law whose every cell an earlier configuration's equals named under
    it, :func:`~rcforce_gym.outputs.text.shared_laws`), one column per rated scenario (:func:`_columns`): its mean
    headline over seeds (None where no rated scenario ran)."""
    confs = [c for c in doc["configurations"] if c["configuration"] != CEILING]
    columns = _columns(confs)
    if not columns:
        return None
    cells = {(c["configuration"], c["scenario"]): c for c in confs}
    names = list(dict.fromkeys(c["configuration"] for c in confs if c["scenario"] in columns))
    values = {n: {s: _values(cells[n, s]) for s in columns if (n, s) in cells} for n in names}
    shared = shared_laws(values, {c["configuration"]: c.get("kind", "") for c in confs})
    also = also_named(shared)
    table = Table(title="Headline (N): RMS force error after contact, mean over seeds; ✗k/n: k of n terminated")
    table.add_column("configuration", no_wrap=True)
    for scenario in columns:
        table.add_column(SHORT.get(scenario, scenario), justify="right")
    for name in (n for n in names if n not in shared):
        label = "\n".join([name, *(f" = {a}" for a in also.get(name, []))])  # a base law it stands for, a line each
        table.add_row(label, *(_headline_cell(cells.get((name, s))) for s in columns))
    return table


def _values(c: dict[str, Any]) -> tuple:
    """What :func:`~rcforce_gym.outputs.text.shared_laws` compares of a cell: its headline and its terminations."""
    return (c["metrics"][HEADLINE]["mean"], c["metrics"]["terminated"]["mean"])


def claims_table(claims: list[dict[str, Any]]) -> Table | None:
    """The paper's claims: section, whether each holds, the claim, measured beside the paper's figure."""
    if not claims:
        return None
    held = sum(c["holds"] is True for c in claims)
    failed = sum(c["holds"] is False for c in claims)
    table = Table(title=f"The paper's claims (§3): {held} hold, {failed} fail, {len(claims) - held - failed} n/a")
    table.add_column("§", no_wrap=True)
    table.add_column("holds", no_wrap=True)
    table.add_column("claim", ratio=1)
    table.add_column("measured (paper)", no_wrap=True, justify="right")
    for c in claims:
        paper, measured = claim_figures(c)
        table.add_row(c["section"], _HOLDS[c["holds"]], c["claim"], f"{measured} ({paper})")
    return table


def print_report(doc: dict[str, Any], console: Console | None = None, interfaces: bool = False) -> None:
    """The headline table and the paper's claims (the full tables: summary.md); with ``interfaces``, what each
    learned configuration's action does (train.py's comparison, whose run writes no summary.md)."""
    console = console or Console()
    for table in (headline_table(doc), claims_table(doc["paper_claims"])):
        if table is not None:
            console.print(table)
    if interfaces:
        for name, action in learned_interfaces(doc).items():
            console.print(f"[bold]{name}[/]: {action}", highlight=False)


def time_line(b: dict[str, Any]) -> str:
    """Where a run's time went, in one sentence (budget.json has every part)."""
    share = b["mujoco_share_of_rollouts"]
    rate = b["control_steps_per_s"]
    return (
        f"Where the time went: {b['total_s']:.1f} s in all; rollouts {b['rollouts_s']:.1f} s on {b['workers']} "
        f"worker(s) (MuJoCo {'–' if share is None else f'{100 * share:.0f} %'} of their work, "
        f"{'–' if rate is None else f'{rate:,.0f}'} control steps/s), reports {b['reports_s']:.1f} s, "
        f"figures {b['figures_s']:.1f} s, start {b['fixed_s']:.1f} s"
    )


def print_summary(doc: dict[str, Any], budget: dict[str, Any], out: Path, written: list[Path],
                  console: Console | None = None) -> None:  # fmt: skip
    """The run's summary: :func:`print_report`, then where its files are and where its time went."""
    console = console or Console()
    print_report(doc, console)
    figures = [p.name for p in written if p.suffix == ".png"]
    files = [p.name for p in written if p.suffix != ".png"]
    console.print(
        f"Wrote {out}: {', '.join(files)} (summary.md has every table) and {len(figures)} figures", highlight=False
    )
    console.print(time_line(budget), highlight=False)
