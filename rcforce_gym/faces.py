"""What the two Gymnasium faces share: their setup from the arguments, ``dt``, rendering and the public
action maps.

The single env (:class:`rcforce_gym.env.ContactForceEnv`) and the vector env
(:class:`rcforce_gym.vector.ContactForceVectorEnv`) are both a :class:`GymnasiumFace` on the core
(:mod:`.core`): each validates its arguments, builds its core and renders through the methods here, and
keeps only its own API (Gymnasium's ``Env`` or ``VectorEnv``).  Every user of the core builds it, and the
faces' spaces and ``dt``, through :func:`build_core`, :func:`single_spaces` and :func:`step_seconds`: the
SB3 adapter (:mod:`.sb3`, which renders nothing) and the ceiling's replay too.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from . import actions
from .arguments import RENDER_ARGUMENTS, check_names, resolve
from .config import make_config
from .core import ContactForceCore
from .rendering import RenderSettings, SceneRenderer
from .spaces import check_nthread, check_num_envs, observation_space


def build_core(config, num_envs: int = 1, nthread: int | None = None,
               env_options: list[dict] | None = None) -> ContactForceCore:  # fmt: skip
    """The batched core of ``num_envs`` envs on ``config`` (:func:`rcforce_gym.config.make_config`'s), ``num_envs``
    and ``nthread`` validated (ValueError naming them); ``env_options``: one dict of reset options per env."""
    return ContactForceCore(config, check_num_envs(num_envs), check_nthread(nthread), env_options)


def single_spaces(config) -> tuple[spaces.Box, spaces.Box]:
    """One env's observation space and action space (``Box(-1, 1)`` of the mode's width)."""
    action_space = spaces.Box(-1.0, 1.0, shape=(config.n_actions,), dtype=np.float32)
    return observation_space(
        config.observe_loop, config.observe_history, config.observe_drive, config.n_actions
    ), action_space


def step_seconds(config) -> float:
    """Simulated time of one ``step``, s: control period × ``frame_skip`` (with ``decide_at_contact`` the step
    in which an env first senses contact is shorter)."""
    return config.control_period * config.frame_skip


class PhysicalActions:
    """The public action mappings of both faces: analytic policies act in N, N m and gains through them.

    Needs ``self.core`` (a :class:`~rcforce_gym.core.ContactForceCore`) and ``self.config``.
    """

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Name of every observation entry (see the Observation Space table)."""
        return self.core.observation_names

    @property
    def position_gains(self):
        """The servo's position gains (ka kg, kv N s/m, kp N/m)."""
        return self.config.position_gains

    @property
    def stiffness_estimate(self) -> float:
        """K̂e (N/m) of the gains-mode law, unless a reset option overrides it."""
        return self.config.fixed["stiffness_estimate"]

    @property
    def control_period(self) -> float:
        """T, s: one control step."""
        return self.config.control_period

    @property
    def torque_action_max(self) -> float:
        """τ (N m) of a torque action of 1: the correction's scale (``torque_base`` "servo" or "poles"),
        or the raw range (``torque_base="none"``: ``EnvConfig.torque_action_max``, ``torque_limit`` or 100 N m;
        with ``rated_authority`` a rated drive's rating)."""
        return self.core.torque_action_scale

    def action_to_v(self, action) -> np.ndarray:
        """Residual action → v (N): s a (``residual_base`` "position"; for "reaction_compensation"
        and "poles" the correction in free space, which grows to s_c a along a loaded direction), or
        v_s sinh(a asinh(v_max / v_s)) ("none")."""
        if self.config.residual_base == "none":
            return actions.action_to_v(action)
        return np.asarray(action, dtype=float) * self.config.residual_scale

    def v_to_action(self, v) -> np.ndarray:
        """Inverse of :meth:`action_to_v`; out-of-range values map outside [−1, 1] (and are clipped)."""
        if self.config.residual_base == "none":
            return actions.v_to_action(v)
        return np.asarray(v, dtype=float) / self.config.residual_scale

    def action_to_torque(self, action) -> np.ndarray:
        """Torque action → joint torques (N m): τ_max a, added to the servo's for ``torque_base`` "servo" and "poles"."""
        return actions.action_to_torque(action, self.torque_action_max)

    def torque_to_action(self, torque) -> np.ndarray:
        """Inverse of :meth:`action_to_torque`."""
        return actions.torque_to_action(torque, self.torque_action_max)

    def action_to_gains(self, action) -> np.ndarray:
        """Gains action (…, 3) → (kfp, kfv, kfi): placed poles on the estimated wall ("poles"), or
        log-uniform on ``GAIN_RANGES`` ("paper"; "rated" on a rated drive: ``RATED_GAIN_RANGES``).  With
        ``gains_stiffness_margin`` the ωf range is the current episode's (env 0's in a vector env)."""
        if self.config.gains_parametrization == "poles":
            g = self.position_gains
            return actions.action_to_pole_gains(action, self.stiffness_estimate, g.ka, g.kv, g.kp, self._wf_top())
        return actions.action_to_gains(action, self.config.gain_ranges)

    def gains_to_action(self, gains) -> np.ndarray:
        """Inverse of :meth:`action_to_gains` for one gain triple; gains must be positive."""
        if self.config.gains_parametrization == "poles":
            g = self.position_gains
            return actions.pole_gains_to_action(gains, self.stiffness_estimate, g.ka, g.kv, g.kp, self._wf_top())
        return actions.gains_to_action(gains, self.config.gain_ranges)

    def _wf_top(self):
        """The ``gains_stiffness_margin`` table of env 0's episode, or None without a margin."""
        return None if self.config.gains_stiffness_margin is None else self.core.ep["wf_top"][0].copy()


class GymnasiumFace(PhysicalActions):
    """The setup, ``dt`` and rendering of a Gymnasium face; the face's class sets ``metadata["render_modes"]``."""

    def _setup(
        self,
        where: str,
        kwargs: dict[str, Any],
        render_mode: str | None,
        num_envs: int = 1,
        nthread: int | None = None,
        env_options: list[dict] | None = None,
    ) -> int:
        """Validate the face's arguments and build its core of ``num_envs`` envs; returns N.

        The unknown names are refused first (TypeError naming ``where``), then ``num_envs``, the
        configuration, the render arguments and ``nthread`` (ValueError naming the argument).
        """
        check_names(kwargs, where)
        render = {k: kwargs.pop(k) for k in RENDER_ARGUMENTS if k in kwargs}
        n = check_num_envs(num_envs)
        self.config = make_config(**kwargs)
        self._render_settings = RenderSettings.make(
            resolve({"render_mode": render_mode, **render}, ("render",)), self.metadata["render_modes"]
        )
        self.render_mode = render_mode
        self.core = build_core(self.config, n, nthread, env_options)
        self._render_settings.check_camera(self.core.physics.model)
        self.action_mode = self.config.action_mode
        self.metadata = {**self.metadata, "render_fps": int(np.round(1.0 / self.dt))}
        self._renderer = None
        return n

    @property
    def dt(self) -> float:
        """Simulated time of one ``step``: control period × ``frame_skip``, s (with ``decide_at_contact``
        the step in which an env first senses contact is shorter: the single env's ``info["substeps"]``
        lists its control steps, the vector env's ``info["substep_count"]`` counts them)."""
        return step_seconds(self.config)

    def _render_frames(self, started: bool, sims) -> list | None:
        """The frames of simulations ``sims`` in ``render_mode`` (None without one); ResetNeeded before
        the first reset.  The renderer is made at the first frame."""
        if self.render_mode is None:
            return None
        if not started:
            raise ResetNeeded("call reset() before render()")
        if self._renderer is None:
            self._renderer = SceneRenderer(self.core.physics, self._render_settings)
        return [self._renderer.render(self.render_mode, sim=i) for i in sims]

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None  # ctypes pointers of the GL context do not pickle; a new one is made on demand
        return state
