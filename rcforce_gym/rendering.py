"""Rendering one simulation of the batch with Gymnasium's ``MujocoRenderer``.

The compliant wall is drawn so that its indentation shows: the undeformed plane is a translucent
slab, and where the tip presses in, a thin plate (the pressed surface) moves with the tip to its
penetration depth.  The wall's reaction on the tip is an arrow of a stated scale
(``FORCE_ARROW_SCALE``), printed in the frame's corner.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

#: Length of the force arrow per newton of wall force, m/N.
FORCE_ARROW_SCALE = 0.01
#: Half-width (m) of the pressed plate drawn along the wall at the tip.
DENT_HALF_WIDTH = 0.12
DEFAULT_CAMERA = "side_view"


@dataclass(frozen=True)
class RenderSettings:
    """Validated render arguments (Reacher-v5's meanings)."""

    render_mode: str | None
    width: int
    height: int
    camera_name: str | None
    camera_id: int | None
    default_camera_config: dict[str, Any] | None

    @classmethod
    def make(cls, values: dict[str, Any], modes) -> RenderSettings:
        """The settings of a face that renders ``modes``, from the render arguments (each already
        validated by its definition, :data:`rcforce_gym.arguments.ARGUMENTS`)."""
        render_mode, camera_name, camera_id = values["render_mode"], values["camera_name"], values["camera_id"]
        config = values["default_camera_config"]
        if render_mode is not None and render_mode not in modes:
            raise ValueError(f"render_mode must be None or one of {list(modes)}, got {render_mode!r}")
        if camera_name is not None and camera_id is not None:
            raise ValueError("give camera_name or camera_id, not both")
        if camera_name is None and camera_id is None:
            camera_name = DEFAULT_CAMERA if config is None else None
            camera_id = None if config is None else -1
        return cls(render_mode, values["width"], values["height"], camera_name, camera_id, config)

    def check_camera(self, model: mujoco.MjModel) -> None:
        """ValueError if the camera is not one of ``model``'s."""
        if self.camera_name is not None and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera_name) < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
            raise ValueError(f"camera_name {self.camera_name!r} is not a camera of the model; cameras: {names}")
        if self.camera_id is not None and not -1 <= self.camera_id < model.ncam:
            raise ValueError(f"camera_id must be in [-1, {model.ncam - 1}] (-1: the free camera), got {self.camera_id}")


class SceneRenderer:
    """Renders simulation ``sim`` of an :class:`~rcforce_gym.physics.ArmWallPhysics`."""

    def __init__(self, physics, settings: RenderSettings):
        from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

        self.physics = physics
        self.model = physics.mj_model(0)
        self.data = mujoco.MjData(self.model)
        settings.check_camera(self.model)
        self.model.vis.global_.offwidth = max(settings.width, self.model.vis.global_.offwidth)
        self.model.vis.global_.offheight = max(settings.height, self.model.vis.global_.offheight)
        self._renderer = MujocoRenderer(
            self.model,
            self.data,
            default_cam_config=settings.default_camera_config,
            width=settings.width,
            height=settings.height,
            camera_id=settings.camera_id,
            camera_name=settings.camera_name,
        )

    def render(self, render_mode: str, sim: int = 0):
        p = self.physics
        p.mj_model(sim, self.model)
        p.mj_data(sim, self.data, self.model)
        viewer = self._renderer._get_viewer(render_mode)
        force = p.wall_force()[sim]
        magnitude = float(np.linalg.norm(force))
        tip = p.tip_position()[sim]
        normal = p.wall_normal[sim]
        if magnitude > 1e-3:
            tangent = np.array([-normal[1], normal[0]])
            # the pressed surface: a thin plate at the tip's depth, parallel to the wall
            rot = np.column_stack([np.append(normal, 0.0), np.append(tangent, 0.0), [0.0, 0.0, 1.0]])
            viewer.add_marker(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=np.append(tip + 0.004 * normal, 0.0),
                mat=rot.ravel(),
                size=np.array([0.004, DENT_HALF_WIDTH, 0.05]),
                rgba=np.array([0.45, 0.28, 0.15, 0.9]),
            )
            # the wall's reaction on the tip, along −n
            z = -np.append(normal, 0.0)
            x = np.append(tangent, 0.0)
            arrow = np.column_stack([x, np.cross(z, x), z])
            viewer.add_marker(
                type=mujoco.mjtGeom.mjGEOM_ARROW,
                pos=np.append(tip, 0.06),
                mat=arrow.ravel(),
                size=np.array([0.015, 0.015, FORCE_ARROW_SCALE * magnitude]),
                rgba=np.array([0.9, 0.1, 0.1, 1.0]),
            )
        if hasattr(viewer, "_overlays"):
            viewer._overlays.clear()  # Gymnasium's viewers keep overlays between frames
            viewer.add_overlay(mujoco.mjtGridPos.mjGRID_TOPLEFT, "wall force", f"{magnitude:.2f} N")
            viewer.add_overlay(mujoco.mjtGridPos.mjGRID_TOPLEFT, "arrow", f"{100 * FORCE_ARROW_SCALE:g} cm per N")
        return self._renderer.render(render_mode)

    def close(self) -> None:
        self._renderer.close()
