"""Registered presets: one Gymnasium id per interface a policy of this project acts through.

A preset is ``ContactForce-v0`` with some of its arguments set (Gymnasium's convention:
``LunarLanderContinuous-v3`` is ``LunarLander`` with ``continuous=True``), so that
``gymnasium.make(ID)`` and ``python -m rl_zoo3.train --env ID --conf-file F`` need nothing else.
``import rcforce_gym`` registers them all; any argument can still be overridden in ``make``.

- ``ContactForce-v0``: the defaults.
- ``ContactForcePaper-v0``: the paper's interface, where the analytic and classic baselines act.
- ``ContactForceStableGains-v0``: the stable gains box, where ``stable_poles`` acts.
- ``ContactForceRated-v0``: the defaults on the rated arm that every scenario but the paper's runs on.
- ``ContactForceTorqueHybrid-v0``, ``ContactForceTorqueImpedance-v0``: a torque correction on the tuned hybrid or
  impedance law, run in the kernel as its baseline runs it (a zero action is that baseline's row).
- One id per shipped recipe (``ContactForceGains-v0`` ...): the interface and training reward of
  a configuration in ``agents/trained``; its hyperparameters are ``agents/hyperparams/ppo_<name>.yml``.
- The learner presets' v1 (:data:`V1_CHANGES`), beside their v0: the same interfaces with the action's authority
  fitted to the rated arm's drives (``rated_authority``), so that a random action explores there too
  (:mod:`rcforce_gym.random_policy`); ``ContactForceAdaptive-v1``: the anchor's raw gains on the rated arm's
  ranges.  A v1 shares its v0's name (and hyperparameter file); :func:`by_name` gives the v0.

Ids are versioned as Gymnasium's are (the env's docstring keeps the Version History): a preset
whose dynamics, reward or observation change gets a new version, and its old id goes to
:data:`RETIRED`, so that ``gymnasium.make`` of it raises ``gymnasium.error.DeprecatedEnv`` naming
the successor.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

from gymnasium.envs.registration import get_env_id, parse_env_id, register, registry
from gymnasium.error import DeprecatedEnv

from .actuator import RATED_ARM
from .arguments import ARGUMENTS, check_names, names_in


@dataclass(frozen=True)
class Preset:
    """One registered id.

    Attributes:
        id: the Gymnasium id.
        name: its short name: a shipped configuration is ``<algo>_<name>``, its hyperparameters
            ``agents/hyperparams/<algo>_<name>.yml``.
        summary: one line for the docs.
        kwargs: the arguments it sets (the rest keep their defaults).
    """

    id: str
    name: str
    summary: str
    kwargs: dict[str, Any] = field(default_factory=dict)

    def interface(self) -> dict[str, Any]:
        """The interface arguments it sets: how an agent acting through it acts (reward and scenario aside)."""
        return {k: v for k, v in self.kwargs.items() if k in names_in("interface")}


#: what every shipped correction and the gains recipe share: the loop observed, the impact met
#: with a decision, a pole box stable on the episode's own loop for walls up to 8 K̂e, the sensor tared
_LOOP_AWARE = {"frame_skip": 5, "observe_loop": True, "decide_at_contact": True, "gains_stiffness_margin": 8.0,
               "tare_force": True}  # fmt: skip
#: the adaptive anchor's interface: raw gains with a bumpless integral, the loop observed, the sensor tared
_ADAPTIVE = {"action_mode": "gains", "gains_parametrization": "paper", "gains_integral": "bumpless",
             "observe_loop": True, "tare_force": True}  # fmt: skip
#: the poles base of the shipped corrections: the box's fastest corner (ζ 1.2, p 1.5 1/s)
_FASTEST_CORNER = (1.0, 1.0, -0.3)
#: the v1 learner presets: the action's authority fitted to a rated arm's drives (``rated_authority``)
_RATED_AUTHORITY = {"rated_authority": True}
#: the v1 poles bases: the stable-poles law tuned on the rated arm (agents/tuning_grids/rated/tuned.json: ωf
#: near the box's 30 rad/s floor, ζ 1.2, p 3 1/s, in the box up to 32 K̂e), which its drives hold; the fastest
#: corner drives them into a limit cycle at their rate limit
_RATED_BASE = {"poles_base_action": (-0.9, 1.0, 0.0), "gains_stiffness_margin": 32.0}
#: the v1 gains boxes: stable up to 32 K̂e, as the rated arm's tuned stable-poles law and ppo_gains's recipe are
#: (the 8 K̂e box's faster laws drive the rated drives into a limit cycle at their rate limit on walls stiffer than
#: K̂e: 6 and 10 of 20 random episodes on the rated arm's randomized walls survived on the gains and stable-gains ids)
_RATED_BOX = {"gains_stiffness_margin": 32.0}
#: the classic laws' corrections: a small torque authority on the law as its baseline runs it, a decision every 5 ms and
#: at the impact, the loop and the drive's state observed, the headline's squared error as the training reward
_CLASSIC_CORRECTION = {"torque_scale": 8.0, "frame_skip": 5, "decide_at_contact": True, "observe_loop": True,
                       "observe_drive": True, "reward_mode": "headline"}  # fmt: skip
_RATED_NOTE = "; v1: the action's authority what the rated drives can take back before their rated speed"

PRESETS: dict[str, Preset] = {
    p.id: p
    for p in (
        Preset("ContactForce-v0", "default",
               "the defaults: a bounded residual v = 100 N · a on position control, one action per 1 ms"),
        Preset("ContactForcePaper-v0", "paper",
               "the paper's interface: v of eq. 7 over its full range (3e4 N), one action per 1 ms; the analytic "
               "and classic baselines act here",
               {"action_mode": "residual", "residual_base": "none"}),
        Preset("ContactForceStableGains-v0", "stable_gains",
               "RC's gains by pole placement in the box stable on the episode's own loop for walls up to 8 K̂e, "
               "one action per 1 ms; stable_poles acts here",
               {"action_mode": "gains", "gains_stiffness_margin": 8.0}),
        Preset("ContactForceGains-v0", "gains",
               "the gains interface (ppo_gains trains here, its YAML narrowing the box to 32 K̂e): tunes RC's law every "
               "5 ms in the stable box, the loop observed, a bumpless integral, a decision at the impact; trains "
               "with the quadratic force error (w 2, cap 20 N)",
               {"action_mode": "gains", **_LOOP_AWARE, "gains_integral": "bumpless", "reward_force_error": 2.0,
                "reward_force_error_cap": 20.0}),
        Preset("ContactForceResidualPoles-v0", "residual_poles",
               "the residual correction (no shipped agent): v = v_law + a · (10 N free, 500 N loaded) "
               "on the stable box's fastest constant law, every 5 ms",
               {"action_mode": "residual", "residual_base": "poles", "residual_scale": 10.0,
                "residual_contact_scale": 500.0, "poles_base_action": _FASTEST_CORNER, **_LOOP_AWARE}),
        Preset("ContactForceTorquePoles-v0", "torque_poles",
               "the torque correction (ppo_torque_poles trains here, its YAML setting the base law to the tuned "
               "stable-poles law): ±50 N·m on the servo driven by a constant law of the stable box (by default its "
               "fastest), every 5 ms",
               {"action_mode": "torque", "torque_base": "poles", "torque_scale": 50.0,
                "poles_base_action": _FASTEST_CORNER, **_LOOP_AWARE}),
        Preset("ContactForceResidual-v0", "residual",
               "the from-scratch residual (no shipped agent): v = 100 N · a on position control, every 5 ms",
               {"action_mode": "residual", "frame_skip": 5}),
        Preset("ContactForceMemory-v0", "memory",
               "the memory interface (ppo_memory trains here, its YAML setting the base law to the tuned "
               "stable-poles law): ±50 N·m on the servo driven by a constant law of the box stable on the "
               "episode's loop (by default its fastest, up to 6 K̂e), every 5 ms, the sensor tared, the last 10 "
               "control steps' force and tip state observed",
               {"action_mode": "torque", "torque_base": "poles", "torque_scale": 50.0,
                "poles_base_action": _FASTEST_CORNER, **_LOOP_AWARE, "gains_stiffness_margin": 6.0,
                "tare_force": True, "observe_history": 10}),
        Preset("ContactForceAnchored-v0", "anchored",
               "the anchored recipe (ppo_anchored): corrects the adaptive anchor's gains by ±0.15 of the gains "
               "action every 5 ms (the anchor runs in the agent, on this interface's raw gains), the sensor tared, "
               "the loop and the last 10 control steps' force and tip state observed",
               {**_ADAPTIVE, "frame_skip": 5, "decide_at_contact": True, "observe_history": 10}),
        Preset("ContactForceAdaptive-v0", "adaptive",
               "the adaptive anchor's interface: the force law's raw gains every 1 ms (bumpless), the loop "
               "observed, the sensor tared; adaptive_poles acts here",
               _ADAPTIVE),
        Preset("ContactForceOracle-v0", "oracle",
               "the told laws' interface: a poles action in the box stable on the episode's loop for walls up to "
               "2 K̂e, the sensor tared; the hindsight-best law's grid acts here with K̂e set to each episode's "
               "true wall",
               {"action_mode": "gains", "gains_stiffness_margin": 2.0, "tare_force": True}),
        Preset("ContactForceRated-v0", "rated",
               "the defaults on the rated arm: Franka Research 3 joint drives, a servo that knows the nominal arm, a "
               "0.1 kg tool on a tared sensor rated 0.05 N (the rated benchmark's arm, rcforce_gym.actuator)",
               RATED_ARM),
        Preset("ContactForceTorque-v0", "torque",
               "the from-scratch torque correction (ppo_torque): ±50 N·m on position control's torques, every 10 ms",
               {"action_mode": "torque", "frame_skip": 10}),
        Preset("ContactForceTorqueHybrid-v0", "torque_hybrid",
               "the hybrid correction (ppo_torque_hybrid trains here): ±8 N·m on the servo driven by the tuned hybrid "
               "law, which runs every control period as its baseline does (a zero action is its row), every 5 ms, a "
               "decision at the impact, the loop and the drive observed; trains on the headline's squared error",
               {"action_mode": "torque", "torque_base": "hybrid", **_CLASSIC_CORRECTION}),
        Preset("ContactForceTorqueImpedance-v0", "torque_impedance",
               "the impedance correction: ±8 N·m on the servo driven by the tuned impedance law (a zero action is its "
               "row), every 5 ms, a decision at the impact, the loop and the drive observed; trains on the "
               "headline's squared error",
               {"action_mode": "torque", "torque_base": "impedance", **_CLASSIC_CORRECTION}),
    )
}  # fmt: skip
_BOX_NOTE = ", its box stable up to 32 K̂e (the rated arm's tuned stable-poles box), not 8"
_BASE_NOTE = ", its poles base the rated arm's tuned stable-poles law ((−0.9, 1, 0) in the box up to 32 K̂e)"
#: the learner presets' v1: each v0's arguments with ``rated_authority``, the gains boxes and the poles bases
#: the rated arm's (on ideal drives the residual, torque and oracle ids act as their v0).  ``ContactForce-v0`` is
#: the environment itself, whose every argument keeps v0 (``rated_authority`` off by default): its defaults with
#: the v1 map on the rated arm are ``ContactForceRated-v1``
V1_CHANGES = {
    "ContactForceRated-v0": (_RATED_AUTHORITY, ""),
    "ContactForceStableGains-v0": ({**_RATED_AUTHORITY, **_RATED_BOX}, _BOX_NOTE),
    "ContactForceGains-v0": ({**_RATED_AUTHORITY, **_RATED_BOX}, _BOX_NOTE),
    "ContactForceResidualPoles-v0": ({**_RATED_AUTHORITY, **_RATED_BASE}, _BASE_NOTE),
    "ContactForceTorquePoles-v0": ({**_RATED_AUTHORITY, **_RATED_BASE}, _BASE_NOTE),
    "ContactForceResidual-v0": (_RATED_AUTHORITY, ""),
    "ContactForceMemory-v0": ({**_RATED_AUTHORITY, **_RATED_BASE}, _BASE_NOTE),
    "ContactForceOracle-v0": (_RATED_AUTHORITY, ""),
    "ContactForceTorque-v0": (_RATED_AUTHORITY, ""),
}
for _old_id, (_change, _note) in V1_CHANGES.items():
    _old = PRESETS[_old_id]
    _new_id = _old_id.replace("-v0", "-v1")
    PRESETS[_new_id] = Preset(_new_id, _old.name, _old.summary + _RATED_NOTE + _note, {**_old.kwargs, **_change})
PRESETS["ContactForceAdaptive-v1"] = Preset(
    "ContactForceAdaptive-v1", "adaptive",
    "the adaptive anchor's interface (adaptive_poles acts here): v0's, its raw gains on a rated arm on the ranges its "
    "drives hold (kfp 0.5–1e3, kfv 0.05–5 s, kfi 1–1e4 1/s; v0's floors, kfp 100, kfv 0.5 s, kfi 600 1/s, are far above "
    "them), on ideal drives v0's",
    {**_ADAPTIVE, "gains_parametrization": "rated"},
)  # fmt: skip
DEFAULT_ID = "ContactForce-v0"
PAPER_ID = "ContactForcePaper-v0"
STABLE_GAINS_ID = "ContactForceStableGains-v0"
#: the adaptive anchor's interface (its v0, the paper's ranges on every arm, keeps its behaviour)
ADAPTIVE_ID = "ContactForceAdaptive-v1"
ORACLE_ID = "ContactForceOracle-v0"

for _preset in PRESETS.values():  # every preset is valid ContactForce-v0 arguments
    check_names(_preset.kwargs, _preset.id, ("interface", "scenario", "loop", "reward"))
    for _name, _value in _preset.kwargs.items():
        ARGUMENTS[_name].check(_value)


#: Retired ids, each with the registered id that replaces it: ``gymnasium.make`` of a retired id raises
#: ``DeprecatedEnv`` naming its successor (none is retired yet: the v0 beside each v1 stays, for the shipped
#: agents and the evaluation, which act through it).
RETIRED: dict[str, str] = {}


def retired_message(env_id: str) -> str:
    """Why ``env_id`` (a key of :data:`RETIRED`) no longer makes an env, in Gymnasium's own words for a
    deprecated version, naming the successor."""
    ns, name, version = parse_env_id(env_id)
    return (
        f"Environment version v{version} for `{get_env_id(ns, name, None)}` is deprecated. "
        f"Please use `{RETIRED[env_id]}` instead."
    )


def _refuse_retired(env_id: str, **kwargs: Any):
    """The entry point of a retired id (single and vector): it makes nothing."""
    raise DeprecatedEnv(retired_message(env_id))


def register_ids() -> None:
    """Register every preset with Gymnasium (single and vector entry points), and every retired id with
    an entry point that raises ``DeprecatedEnv`` naming its successor; an id registered already stays."""
    for p in PRESETS.values():
        if p.id not in registry:
            register(
                id=p.id,
                entry_point="rcforce_gym.env:ContactForceEnv",
                vector_entry_point="rcforce_gym.vector:ContactForceVectorEnv",
                kwargs=dict(p.kwargs),
            )
    for old, new in RETIRED.items():
        if old in PRESETS or new not in PRESETS:
            raise ValueError(
                f"RETIRED[{old!r}] = {new!r}: a retired id must not be a preset, and its successor must be one"
            )
        if old not in registry:
            refuse = functools.partial(_refuse_retired, old)
            register(id=old, entry_point=refuse, vector_entry_point=refuse)


def preset(env_id: str) -> Preset:
    """The preset registered as ``env_id`` (a leading ``rcforce_gym:`` is allowed), or ValueError listing them."""
    key = env_id.split(":", 1)[1] if env_id.startswith("rcforce_gym:") else env_id
    if key in RETIRED:
        raise ValueError(retired_message(key))
    if key not in PRESETS:
        raise ValueError(f"{env_id!r} is not an rcforce_gym id; registered: {', '.join(PRESETS)}")
    return PRESETS[key]


def by_name(name: str) -> Preset:
    """The preset whose short name is ``name`` ("gains" → ``ContactForceGains-v0``)."""
    for p in PRESETS.values():
        if p.name == name:
            return p
    raise ValueError(f"no preset named {name!r}; names: {', '.join(p.name for p in PRESETS.values())}")


def presets_table(code: str = "`") -> str:
    """The Markdown table of the presets: id, the arguments it sets, what it is."""
    rows = ["| id | sets | what it is |", "|---|---|---|"]
    for p in PRESETS.values():
        sets = ", ".join(f"{code}{k}={v!r}{code}".replace("'", '"') for k, v in p.kwargs.items()) or "–"
        rows.append(f"| {code}{p.id}{code} | {sets} | {p.summary} |")
    return "\n".join(rows)
