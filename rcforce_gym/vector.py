"""ContactForce-v0 as a native Gymnasium vector env: N arms on one batched core.

    envs = gymnasium.make_vec("ContactForce-v0", num_envs=64, vectorization_mode="vector_entry_point",
                              action_mode="gains", randomize=True)

Semantics (Gymnasium 1.x):

- **Autoreset: next-step** by default (``metadata["autoreset_mode"] = AutoresetMode.NEXT_STEP``,
  Gymnasium's default).  The step after an env's episode ends resets that env: its action is
  ignored and it returns the new episode's first observation with reward 0, terminated and
  truncated False.  With ``autoreset_mode=AutoresetMode.DISABLED`` an env whose episode has ended
  stays as it ended (its action ignored, reward 0, flags False) until ``reset(options={"reset_mask":
  mask})`` restarts it: what a batched evaluation of one episode per env wants.
- **Infos** are a dict of arrays with a leading env axis, each key with a ``_key`` boolean mask,
  as Gymnasium's own vector envs give them (``contact_time`` is masked off before contact,
  ``torque_limit`` for ideal actuators, which have none).  With
  ``frame_skip > 1``, ``info["substeps"]`` holds every control step's record, (N, frame_skip, …)
  arrays, and ``info["substep_count"]`` how many of them each env executed.
- **Seeding is per env**: ``reset(seed=s)`` seeds env i with s + i (or takes a list with one seed
  per env), so env i replays the single env ``gymnasium.make("ContactForce-v0").reset(seed=s + i)``
  bit for bit, including every later episode.  ``reset(options={"reset_mask": mask})`` resets only
  the masked envs; the other options override physical parameters for the new episodes (one
  value, or a sequence of one per env).
- **Bad input**: an action that is not a finite real (N, n_act) array raises ``ValueError`` (naming
  the envs whose actions are not finite) and changes no env's state.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import arguments
from .actuator import has_torque_limit
from .core import StepResult, split_records
from .faces import GymnasiumFace, single_spaces
from .kernel_records import RECORD_KEYS
from .reward import REWARD_TERMS
from .spaces import seeds_for, validate_actions


class ContactForceVectorEnv(GymnasiumFace, VectorEnv):
    """N ContactForce-v0 envs stepped together on MuJoCo's batch executor.

    Args:
        num_envs: N.
        nthread: threads of the batch executor (default: every core; 1 for N = 1).
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default) or ``DISABLED``.
        env_options: one dict per env of per-episode parameters (``reset`` options: task, wall,
            torque limit, sensor, ...) that env always uses, below a reset's own options.
        render_mode: None, "rgb_array" or "depth_array"; ``render()`` returns one frame per env.
        **env_kwargs: the arguments of :class:`rcforce_gym.env.ContactForceEnv` (action mode, task,
            wall, sensor, randomize, ...), the same for every env; per-episode values differ
            through ``randomize`` and ``reset(options=...)``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array", "depth_array"]}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        nthread: int | None = None,
        autoreset_mode=AutoresetMode.NEXT_STEP,
        env_options: list[dict] | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ):
        try:
            autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"autoreset_mode must be AutoresetMode.NEXT_STEP or DISABLED, got {autoreset_mode!r}"
            ) from None
        if autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED):
            raise ValueError(f"autoreset_mode must be AutoresetMode.NEXT_STEP or DISABLED, got {autoreset_mode!r}")
        self.num_envs = self._setup("ContactForceVectorEnv", kwargs, render_mode, num_envs, nthread, env_options)
        self.single_observation_space, self.single_action_space = single_spaces(self.config)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**self.metadata, "autoreset_mode": autoreset_mode}
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    def reset(self, *, seed=None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            ids = np.arange(self.num_envs)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != bool:
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), got {mask!r}"
                )
            ids = np.flatnonzero(mask)
        seeds = seeds_for(seed, self.num_envs)
        plans = self.core.check_reset(ids, options)  # everything checked before anything changes
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) else None)
        self.core.reset(ids, None if seeds is None else [seeds[i] for i in ids], options, plans)
        self._autoreset[ids] = False
        self._started = True
        return self.core.observation(), self._infos(None)

    def step(self, actions):
        if not self._started:
            raise ResetNeeded("call reset() before step()")
        a = validate_actions(actions, self.action_space.shape, self.action_mode, env_axis=True)
        if self.metadata["autoreset_mode"] == AutoresetMode.DISABLED:
            skip = self.core.needs_reset.copy()  # ended envs stay as they ended until reset
        else:
            skip = self._autoreset
            if skip.any():
                self.core.reset(np.flatnonzero(skip))  # each env's generator continues
            self._autoreset = np.zeros(self.num_envs, dtype=bool)
        result = self.core.step(a, record=self.config.frame_skip > 1, skip=skip if skip.any() else None)
        if self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP:
            self._autoreset = result.terminated | result.truncated
        return result.observation, result.reward, result.terminated, result.truncated, self._infos(result)

    def _infos(self, result: StepResult | None) -> dict[str, Any]:
        core, n = self.core, self.num_envs
        everyone = np.ones(n, dtype=bool)
        infos: dict[str, Any] = {}

        def put(key, value, mask=everyone):
            infos[key], infos[f"_{key}"] = value, mask

        record = core.record_of()
        for key in RECORD_KEYS:
            put(key, record[key])
        put("contact_time", np.where(core.force_phase, core.contact_time, 0.0), core.force_phase.copy())
        zeros = np.zeros(n, dtype=bool)
        put("sim_unstable", zeros if result is None else result.sim_unstable.copy())
        put("unsafe_force", zeros if result is None else result.unsafe_force.copy())
        put("unsafe_speed", zeros if result is None else result.unsafe_speed.copy())
        for key in ("wall_position", "wall_stiffness", "force_target"):
            put(key, core.params[key].copy())
        put("wall_normal", core.normal.copy())
        put("episode_duration", core.ep["episode_steps"] * core.period)
        limited = has_torque_limit(core.ep["joint_limit"])  # per-joint torque limits, N m (not for ideal drives)
        put("torque_limit", np.where(limited[:, None], core.ep["joint_limit"], 0.0), limited)
        if self.action_mode == "gains":
            put("gains", core.gains.copy())
        terms = np.zeros((n, 4)) if result is None else result.reward_terms
        for j, key in enumerate(REWARD_TERMS):
            put(f"reward_{key}", terms[:, j].copy())
        if result is not None and result.substeps:
            k = len(result.substeps)
            sub = split_records(np.stack(result.substeps, axis=1))
            if k < self.config.frame_skip:  # every env ended early: pad with the last record
                sub = {
                    key: np.concatenate([v, np.repeat(v[:, -1:], self.config.frame_skip - k, axis=1)], axis=1)
                    for key, v in sub.items()
                }
            put("substeps", sub)
            put("substep_count", result.substep_count.copy())
        return infos

    def render(self):
        frames = self._render_frames(self._started, range(self.num_envs))
        return None if frames is None else tuple(frames)

    def close_extras(self, **kwargs):
        self._close_renderer()


_P = inspect.Parameter
ContactForceVectorEnv.__init__.__signature__ = arguments.signature(
    _P("num_envs", _P.POSITIONAL_OR_KEYWORD, default=1),
    _P("nthread", _P.POSITIONAL_OR_KEYWORD, default=None),
    _P("autoreset_mode", _P.POSITIONAL_OR_KEYWORD, default=AutoresetMode.NEXT_STEP),
    _P("env_options", _P.POSITIONAL_OR_KEYWORD, default=None),
    _P("render_mode", _P.POSITIONAL_OR_KEYWORD, default=None),
)
