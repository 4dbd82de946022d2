"""The registry of policies: a baseline added as one module (here, a class in this file) and one registration is
run by the benchmark and found in the statistics, the report and the figures; an undeclared name is an error."""

from __future__ import annotations

import numpy as np
import pytest

from rcforce_gym.agents.analytic import AnalyticPolicy
from rcforce_gym.measurement.statistics import aggregates, best_classical, configurations
from rcforce_gym.outputs import plots
from rcforce_gym.outputs.markdown import markdown_report
from rcforce_gym.outputs.report import summary
from rcforce_gym.policies import registry
from rcforce_gym.policies.registry import Declaration, UndeclaredPolicy
from rcforce_gym.policies.specs import PolicySpec, baseline_specs
from rcforce_gym.protocol.scenarios import benchmark_scenarios
from rcforce_gym.running.runner import run_benchmark

TOY = "constant_push"
TOY_LABEL = "constant push (a toy)"


class ConstantPush(AnalyticPolicy):
    """A toy law: position control with a constant push v = (push, 0) m/s² along x, into the upright wall."""

    name = TOY

    def __init__(self, env, push: float = 3.0):
        super().__init__(env)
        self.push = float(push)

    def v(self, observation):
        out = np.zeros(np.shape(observation)[:-1] + (2,))
        out[..., 0] = self.push
        return out


@pytest.fixture
def toy():
    declaration = registry.register(
        Declaration(
            TOY, "classical", ConstantPush, style=dict(color="tab:cyan", ls="-", lw=1.2, label=TOY_LABEL), baseline=True
        )
    )
    yield declaration
    registry.unregister(TOY)


@pytest.fixture
def toy_rows(toy):
    scenarios = [s for s in benchmark_scenarios("quick") if s.name in ("regulation", "rated_regulation")]
    specs = [PolicySpec(TOY, TOY), PolicySpec("position_only", "position_only")]
    return run_benchmark(specs, scenarios, progress=False)


def test_a_registered_baseline_runs_among_the_default_baselines(toy):
    assert TOY in [s.name for s in baseline_specs()]
    assert registry.kind_of(TOY) == "classical" and TOY in registry.names("classical")
    assert toy.env_id == ConstantPush.env_id


def test_a_registered_baseline_is_found_in_the_statistics(toy_rows):
    assert {r["policy"] for r in toy_rows} == {TOY, "position_only"}
    confs = {(c["configuration"], c["scenario"]) for c in configurations(toy_rows)}
    assert {(TOY, "regulation"), (TOY, "rated_regulation")} <= confs
    # the best classical baseline is chosen among every declared classical policy, the toy too
    by_policy = {"position_only": {0: 2.0}, TOY: {0: 1.0}}
    assert best_classical(by_policy) == TOY


def test_a_registered_baseline_is_found_in_the_report(toy_rows):
    doc = summary(toy_rows, {"policies": []})
    assert TOY in markdown_report(doc)


def test_a_registered_baseline_is_drawn_with_its_own_style(toy_rows):
    fig = plots.force_figure(toy_rows, "regulation")
    labels = [t.get_text() for ax in fig.axes for legend in [ax.get_legend()] if legend for t in legend.get_texts()]
    labels += [t.get_text() for legend in fig.legends for t in legend.get_texts()]
    assert any(TOY_LABEL in label for label in labels), labels


def test_an_undeclared_name_is_an_error(toy_rows):
    with pytest.raises(UndeclaredPolicy, match="mystery_law"):
        registry.declared("mystery_law")
    # a row of a policy nobody declared is neither drawn nor compared as something else
    rows = [dict(r, policy="mystery_law") if r["policy"] == TOY else r for r in toy_rows]
    with pytest.raises(UndeclaredPolicy, match="mystery_law"):
        plots.force_figure(rows, "regulation")
    with pytest.raises(UndeclaredPolicy, match="mystery_law"):
        configurations(rows)
    # a classical baseline's name with a seed suffix is no seed of it: not merged into its configuration
    suffixed = [dict(r, policy="position_only_s1") if r["policy"] == TOY else r for r in toy_rows]
    with pytest.raises(UndeclaredPolicy, match="position_only_s1"):
        configurations(suffixed)
    with pytest.raises(UndeclaredPolicy, match="position_only_s1"):
        aggregates(suffixed)


def test_learned_seeds_and_base_laws_resolve_to_their_configuration():
    registry.declare_learned("ppo_toy")
    try:
        assert registry.kind_of("ppo_toy_s2") == "learned"
        assert registry.kind_of("ppo_toy_base") == "reference"
        with pytest.raises(UndeclaredPolicy):
            registry.declared("ppo_other_s0")
    finally:
        registry.unregister("ppo_toy")


def test_a_declaration_is_checked():
    with pytest.raises(ValueError, match="kind"):
        Declaration("x", "heuristic")
    with pytest.raises(ValueError, match="style"):
        Declaration("x", "classical", style={"color": "k"})
    with pytest.raises(ValueError, match="style"):
        Declaration("x", "privileged")  # a baseline is never drawn as if it were a learned configuration
    with pytest.raises(ValueError, match="declared already"):
        registry.register(Declaration("hybrid", "learned"))
