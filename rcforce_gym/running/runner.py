"""Run every (policy, scenario) job of a benchmark, batched, through one rollout and one metrics module.

Jobs whose environments share every argument (the scenario's and the policy's interface) run in
one batched rollout (:func:`rcforce_gym.running.rollout.evaluate_batch`); each episode's record goes
through :func:`rcforce_gym.measurement.metrics.episode_metrics`, whatever the policy.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Sequence
from typing import Any

from threadpoolctl import threadpool_limits
from tqdm import tqdm

from rcforce_gym.agents.analytic import NOMINAL_STIFFNESS
from rcforce_gym.arguments import (
    ARGUMENTS,
    OBSERVATION_ONLY,
    SCENARIO_ARGUMENTS,
    canonical_key,
    names_in,
    per_env_split,
)
from rcforce_gym.config import config_of, rescaled_frame_skip
from rcforce_gym.measurement.metrics import HEADLINE, ROW_KEYS
from rcforce_gym.physics import default_threads
from rcforce_gym.policies.specs import ORACLE, PolicySpec, policy_factory
from rcforce_gym.protocol.scenarios import (
    PAPER_GROUPS,
    PLOTTED_GROUPS,
    SENSOR_PIPELINE,
    Scenario,
    drawn_parameters,
)
from rcforce_gym.reset_options import ranges_of
from rcforce_gym.running.rollout import BUDGET, BatchMember, Budget, evaluate_batch

#: the reward group's arguments (with ``end_after_contact``, training only): a learned spec's env arguments never
#: carry them into an evaluated episode
REWARD_ARGUMENTS = names_in("reward")


def _stiffness_estimate(scenario: Scenario) -> float:
    return NOMINAL_STIFFNESS * (1.0 + (scenario.stiffness_error or 0.0))


def env_kwargs_for(spec: PolicySpec, scenario: Scenario) -> dict[str, Any]:
    """The scenario's arguments with the policy's interface: its id's interface arguments (action mode,
    frame skip and the like) and a learned agent's own.  The reward is the benchmark's, the default.

    A learned agent keeps its decision period: at another control rate its frame skip scales.  The
    scenario's sensor pipeline (:data:`rcforce_gym.protocol.scenarios.SENSOR_PIPELINE`: the tare) wins
    over any interface's, so that every policy of a scenario reads its sensor the same way.
    """
    kwargs = dict(scenario.env_kwargs)
    pipeline = {k: kwargs[k] for k in SENSOR_PIPELINE if k in kwargs}
    if not spec.own_interface:
        kwargs.update(spec.interface)
        kwargs.update(pipeline)
        return kwargs
    # the scenario's arguments win; the rest of the agent's env arguments are its interface (the reward's, and a
    # training-only episode end, are the training run's, never the evaluation's: every policy meets the same episodes)
    interface = {k: v for k, v in spec.params["env_kwargs"].items()
                 if k not in REWARD_ARGUMENTS and (k not in SCENARIO_ARGUMENTS or k not in kwargs)}  # fmt: skip
    default_rate = ARGUMENTS["control_frequency"].default
    trained_rate = float(interface.pop("control_frequency", default_rate))
    if "frame_skip" in interface:
        rate = float(kwargs.get("control_frequency", default_rate))
        interface["frame_skip"] = rescaled_frame_skip(interface["frame_skip"], trained_rate, rate)
    kwargs.update(interface)
    kwargs.update(pipeline)
    return kwargs


def jobs_for(specs: list[PolicySpec], scenarios: list[Scenario]) -> list[tuple[PolicySpec, Scenario]]:
    """Every (policy, scenario) pair, each policy as it runs there (:meth:`PolicySpec.on`: the rated scenarios'
    tuned gains); sensitivity only for the policies with a stiffness estimate."""
    return [(p.on(s), s) for p in specs for s in scenarios if s.group != "sensitivity" or p.has_stiffness_estimate]


def _oracle_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The hindsight-best law's grid rows (``hindsight_best[k]``) replaced by one row per episode: the grid's best
    law on it (the lowest RMS force error: the headline on the rated scenarios, the paper's metric on the paper's,
    where a terminated episode is never the best while another law has it; one without the metric never is),
    named ``hindsight_best``; the other rows as they are."""
    out: list[dict[str, Any]] = []
    best: dict[tuple, dict[str, Any]] = {}

    def badness(r):
        # the paper's scenarios by their own metric, a terminated law never the best; the rated benchmark's by its
        # headline alone (it scores a terminated episode to its nominal end), so the pick is never above a member
        if r["group"] in PAPER_GROUPS:
            return (bool(r["terminated"]), float("inf") if r["rms_force_error_N"] is None else r["rms_force_error_N"])
        return (False, float("inf") if r[HEADLINE] is None else r[HEADLINE])

    for r in rows:
        if not r["policy"].startswith(ORACLE + "["):
            out.append(r)
            continue
        key = (r["scenario"], r["seed"])
        if key not in best:
            best[key] = dict(r, policy=ORACLE)
            out.append(best[key])
        elif badness(r) < badness(best[key]):
            best[key].clear()
            best[key].update(r, policy=ORACLE)
    return out


def run_benchmark(specs, scenarios, nthread: int | None = None, progress: bool = True, workers: int = 1,
                  records: Sequence[str] = PLOTTED_GROUPS, share: bool = True) -> list[dict[str, Any]]:  # fmt: skip
    """Run every job in batches and return its rows (metrics per episode) in a fixed order.

    Jobs whose environments share every argument (the scenario's and the policy's interface) run in
    one batched rollout, and within it the jobs of one policy share one policy object, which
    predicts once per step over all their episodes (the task, torque limit and tilt of each
    episode, and K̂e of a policy whose env applies the law, go in its reset options).  The hindsight-best
    law runs as its grid of laws, each told every episode's wall (its K̂e, drawn from the episode's
    seed as the env draws it), and keeps each episode's best (:func:`_oracle_rows`).

    Args:
        specs: the policies; scenarios: the scenarios (:func:`jobs_for` pairs them).
        nthread: threads of MuJoCo's batch executor per process (default: the cores over the workers).
        progress: a progress bar over the episodes.
        workers: processes that run the batches side by side (forked: each batch runs whole in one of
            them, so the rows are the same bit for bit at any count).  On 2 cores 2 workers take about
            half the per-step Python's wall time; 1 runs everything in this process.
        records: the scenario groups whose rows keep their per-step record (default: the figures' groups).
        share: run once the jobs whose episodes are the same (:func:`_same_runs`: policies that read no observation
            and send one action), each job's rows under its own name; False runs every job.
    """
    specs = [s for spec in specs for s in spec.expand()]
    jobs = jobs_for(specs, scenarios)
    batches, same_as = _batches(jobs, records, share)
    bar = tqdm(total=sum(len(s.seeds) for _, s in jobs), desc="episodes", unit="ep", disable=not progress)
    results: list[list | None] = [None] * len(jobs)
    for index, member_results in _run_batches(batches, nthread, workers, bar):
        for js, episodes in zip(batches[index][3], member_results):
            start = 0
            for j in js:
                n = len(jobs[j][1].seeds)
                results[j], start = episodes[start : start + n], start + n
    for j, source in same_as.items():  # a run another job made: its episodes, under this job's name
        results[j] = results[source]
        bar.update(len(jobs[j][1].seeds))
    bar.close()
    return _oracle_rows(_rows(jobs, results, records))


def _batches(jobs: list[tuple[PolicySpec, Scenario]], records: Sequence[str], share: bool) -> tuple[list[tuple], dict]:
    """The jobs grouped into batches: (the env arguments they share, as the first job's were given; the members,
    one per policy object; per member, which episodes keep their records; per member, its jobs' indices), and the
    jobs that run in none, each with the job whose episodes it takes (:func:`_same_runs`)."""
    variants: list[PolicySpec] = []  # each policy as it runs (its tuned variant on the rated scenarios apart)
    for spec, _ in jobs:
        if spec not in variants:
            variants.append(spec)
    groups: dict[Any, list[int]] = {}
    shared: dict[Any, dict[str, Any]] = {}  # each group's env arguments, as its first job's were given
    per_job: list[dict[str, Any]] = []
    kwargs_of: list[dict[str, Any]] = []
    for spec, scenario in jobs:
        # the task and the torque limit vary per env within one batch (reset options)
        kwargs, options = per_env_split(env_kwargs_for(spec, scenario))
        if spec.estimate_in_env:
            options["stiffness_estimate"] = _stiffness_estimate(scenario)
        per_job.append(options)
        kwargs_of.append(kwargs)
    same_as = _same_runs(jobs, kwargs_of, per_job, records) if share else {}
    for j, kwargs in enumerate(kwargs_of):
        if j not in same_as:
            key = canonical_key(kwargs)
            shared.setdefault(key, kwargs)
            groups.setdefault(key, []).append(j)
    batches = []
    for key, group in groups.items():
        # one member per policy object: a spec, and K̂e where the policy itself takes it (RC)
        members: dict[tuple, list[int]] = {}
        for j in group:
            spec, scenario = jobs[j]
            own_estimate = spec.has_stiffness_estimate and not spec.estimate_in_env
            khat = _stiffness_estimate(scenario) if own_estimate else None
            members.setdefault((variants.index(spec), khat), []).append(j)
        batch = []
        for (s, khat), js in members.items():
            seeds = [seed for j in js for seed in jobs[j][1].seeds]
            options = [_episode_options(jobs[j], per_job[j], seed) for j in js for seed in jobs[j][1].seeds]
            batch.append(BatchMember(policy_factory(variants[s], khat), seeds, options))
        # the records asked for (the figures'); the rest are dropped where they are made
        keep = [[jobs[j][1].group in records for j in js for _ in jobs[j][1].seeds] for js in members.values()]
        batches.append((dict(shared[key]), batch, keep, list(members.values())))
    return batches, same_as


def _same_runs(jobs: list[tuple[PolicySpec, Scenario]], kwargs_of: list[dict], options_of: list[dict],
               records: Sequence[str]) -> dict:  # fmt: skip
    """Each job whose episodes an earlier job already makes, with that job: both send one action whatever they
    observe (:attr:`PolicySpec.constant_action`: the same one), on the same seeds, in envs whose arguments differ at
    most in what the observation holds (:data:`~rcforce_gym.arguments.OBSERVATION_ONLY`), with the same episode
    options once an option set to its env's own value is left out, their records kept alike (tests/test_evaluate.py
    holds such pairs equal run apart, and a shared run equal to separate ones, bit for bit).  A job is not taken out
    of a batch where a learned policy's member would come after it: that member's episodes would fall into other
    chunks, and a network's batched products may round otherwise on another row count."""
    first: dict[tuple, int] = {}
    same_as: dict[int, int] = {}
    for j, ((spec, scenario), kwargs) in enumerate(zip(jobs, kwargs_of, strict=True)):
        if spec.constant_action is None:
            continue
        fixed = config_of(kwargs).fixed
        episodes = tuple(canonical_key(_unset_defaults(_episode_options((spec, scenario), options_of[j], s), fixed))
                         for s in scenario.seeds)  # fmt: skip
        outside = {k: v for k, v in kwargs.items() if k not in OBSERVATION_ONLY}
        key = (spec.constant_action, canonical_key(outside), tuple(scenario.seeds), episodes, scenario.group in records)
        same_as[j] = first.setdefault(key, j)
    keys = [canonical_key(kwargs) for kwargs in kwargs_of]
    return {j: source for j, source in same_as.items() if source != j and not _learned_after(j, jobs, keys)}


def _learned_after(j: int, jobs: list[tuple[PolicySpec, Scenario]], keys: list) -> bool:
    """Whether job ``j``'s batch holds a learned policy's member after ``j``'s own (members in the order of their first
    job, as :func:`_batches` orders them)."""
    batch = [i for i, key in enumerate(keys) if key == keys[j]]  # the jobs of j's batch (its env arguments' key)

    def first(spec: PolicySpec) -> int:
        return next(i for i in batch if jobs[i][0] == spec)

    own = first(jobs[j][0])
    return any(jobs[i][0].learned and first(jobs[i][0]) > own for i in batch)


def _unset_defaults(options: dict[str, Any], fixed: dict[str, Any]) -> dict[str, Any]:
    """An episode's options without those set to the env's own value (and drawn by no randomization of it)."""
    drawn = ranges_of(options["randomize"]) if options.get("randomize") else {}
    return {k: v for k, v in options.items() if k in drawn or k not in fixed or v != fixed[k]}


def _rows(jobs: list[tuple[PolicySpec, Scenario]], results: list, records: Sequence[str]) -> list[dict[str, Any]]:
    """One row per episode, in the jobs' order, in the row schema (:data:`~rcforce_gym.measurement.metrics.ROW_KEYS`:
    its policy, scenario, seed, K̂e, return, then its metrics), with its record where ``records`` asks for it."""
    rows = []
    for (spec, scenario), episode_results in zip(jobs, results):
        khat = _stiffness_estimate(scenario)
        for res in episode_results:
            estimate = khat if spec.has_stiffness_estimate else None
            head = (spec.name, spec.env_id, scenario.name, scenario.group, res.seed, estimate, res.episode_return)
            row = {**dict(zip(ROW_KEYS[: len(head)], head, strict=True)), **res.metrics}
            if scenario.group in records:
                row["record"] = res.record
            rows.append(row)
    return rows


#: the batches a forked worker runs (set before the fork: the children inherit them, nothing is pickled in)
_BATCHES: list = []
_NTHREAD: int | None = None


def _run_batch(index: int, progress=None) -> tuple[int, list[list], Budget]:
    """One batch, whole; each episode's record kept only where a figure draws it; with its budget
    (``progress``: called with the episodes of each chunk as it ends)."""
    env_kwargs, batch, keep, _ = _BATCHES[index]
    before = Budget()
    before.add(BUDGET)
    # one BLAS thread: the policies' products are small (256 × 64 at most) and the batches' processes
    # already hold every core; more threads only contend (with two, the policies' time in a default run
    # on two workers rose sixfold, 15 to 98 s)
    with threadpool_limits(limits=1, user_api="blas"):
        member_results = evaluate_batch(env_kwargs, batch, nthread=_NTHREAD, progress=progress)
    for flags, episodes in zip(keep, member_results):
        for kept, res in zip(flags, episodes):
            if not kept:
                res.record = {}
    spent = Budget()
    for name in Budget.FIELDS:
        setattr(spent, name, getattr(BUDGET, name) - getattr(before, name))
    return index, member_results, spent


def _run_batches(batches, nthread: int | None, workers: int, bar):
    """Yield (index, results per member) for every batch: here, or on ``workers`` forked processes, the
    largest batches first; a worker's budget is added to this process's."""
    global _BATCHES, _NTHREAD
    workers = max(1, min(int(workers), len(batches)))
    _BATCHES, _NTHREAD = batches, nthread
    try:
        if workers == 1:
            for index in range(len(batches)):
                yield _run_batch(index, bar.update)[:2]
            return
        order = sorted(range(len(batches)), key=lambda i: -sum(len(m.seeds) for m in batches[i][1]))
        _NTHREAD = nthread if nthread is not None else max(1, default_threads() // workers)
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            for index, member_results, spent in pool.imap_unordered(_run_batch, order):
                BUDGET.add(spent)
                bar.update(sum(len(m.seeds) for m in batches[index][1]))
                yield index, member_results
    finally:
        _BATCHES = []


def _episode_options(job: tuple[PolicySpec, Scenario], options: dict[str, Any], seed: int) -> dict[str, Any]:
    """An episode's reset options: its job's, and for a law told the wall its true stiffness as K̂e."""
    spec, scenario = job
    if not spec.told_the_wall:
        return options
    return {**options, "stiffness_estimate": drawn_parameters(scenario.env_kwargs, seed)["wall_stiffness"]}
