"""The corridor as a Gymnasium environment: one trial per episode, one control tick per step.

:class:`CorridorEnv` drives a :class:`trials.sim.stepping.TrialRun` (the same code as
``loomlab run``): ``reset`` starts a trial of the episode's seed and perceives its first tick,
``step(action)`` commands the rover with the action for one control tick (``1 / camera_hz``;
physics runs at 240 Hz in between) and perceives the next. docs/gym.md describes the spaces,
the reward and the seeding.

- **Observation** (``observation=``): ``"percept"`` the percept vector
  (:class:`trials.gym.observation.PerceptLayout`), ``"image"`` the camera frame (H×W×3
  ``uint8``), ``"dict"`` both (``{"image", "percept"}``).
- **Action** (``action=``), normalised to ``Box(-1, 1)`` as the env checker advises and
  scaled by :attr:`CorridorEnv.action_scale`: ``"curvature"`` (one entry) the curvature
  ``a · u_max / scale`` in 1/m at the trial's constant speed (``u_max`` is given at scale 1,
  as ``speed`` is), or ``"wheels"`` (two) the (left, right)
  wheel speeds ``a · ω_max`` in rad/s, ``ω_max`` the rover's wheel-speed limit.
- **Reward**: ``progress_weight · Δs − collision_penalty · [collision] − effort_weight ·
  mean(a²)``, with ``s`` the rover's position along the straight line from the mean entry
  point to the goal line's midpoint (m) and ``a`` the normalised action.
- **Ends**: ``terminated`` at the goal, on a collision or on leaving the bounds; ``truncated``
  at the time limit (``time_limit_s``).
- **info**: ``t``, ``pose`` (true x, y, θ; for evaluation, never a controller's input),
  ``mode`` and ``supervisor_action`` (the switching supervisor's action on this observation,
  in the action space's form, for imitation learning), ``clearance_m``, ``progress_m``; at the
  end of an episode also ``outcome`` and ``metrics`` (the trial's metrics, as
  ``loomlab run`` reports them).
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from contract.protocols import controller_mode
from robots.drive import DriveLimits
from robots.urdf import RoverSpec
from trials.gym.kinematic import KinematicSimulation
from trials.gym.observation import PerceptLayout
from trials.gym.render import draw_map
from trials.gym.settings import env_settings
from trials.sim.config import default_supervisor_config
from trials.sim.simulation import Simulation
from trials.sim.stepping import TrialRun
from trials.sim.trial import Trial
from trials.sim.vehicle import plan_controller

log = logging.getLogger(__name__)

TERMINAL = ("goal", "collision", "out_of_bounds")


class CorridorEnv(gym.Env):
    """The corridor task for learning and evaluating steering policies (module docstring).

    Keyword arguments (each checked at construction; a bad one raises
    :class:`trials.gym.settings.EnvSettingsError` naming it): ``observation``, ``world`` (name
    or file), ``scale``, ``seed`` (of the first episode when ``reset`` gets none),
    ``perception`` (``"truth"``, ``"vision"`` or ``"blind"``; default truth for percept
    observations, vision otherwise), ``resolution`` (width, height), ``camera_hz``,
    ``hfov_deg``, ``leader`` (a leader rover ahead), ``pixel_std`` or in full
    ``camera_noise`` (a ``CameraNoise`` or a dict of its fields), ``calibration_error`` (a
    dict of the camera's calibration errors, ``TrialConfig.mount_yaw_error_deg`` ...
    ``principal_y_error_px``: each a number, or a ``(low, high)`` pair drawn uniformly per
    episode from its seed, domain randomisation; the draw is in ``info``), ``odometry_noise``,
    ``entry_noise``, ``dynamics`` (``"physics"``: the PyBullet rover; ``"kinematic"``: the
    exact-arc unicycle without PyBullet, percepts only),
    ``action``, ``u_max`` (1/m at scale 1), ``speed`` (m/s at scale 1), ``time_limit_s``, the
    reward weights ``progress_weight``, ``collision_penalty``, ``effort_weight`` (each >= 0),
    ``render_mode`` (``"rgb_array"``) and ``render_view`` (``"camera"``: the camera frame with
    the vision overlay; ``"map"``: a top-down map; default the camera, the map with
    ``dynamics="kinematic"``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, observation: str = "percept", **kwargs: Any) -> None:
        self.settings, self.config, self.world = env_settings(observation, **kwargs)
        s, c = self.settings, self.config
        self.render_mode = s.render_mode
        self.metadata = {**self.metadata, "render_fps": c.camera_hz}
        self.supervisor_config = default_supervisor_config(self.world)
        self.layout = PerceptLayout([lm.id for lm in self.world.landmarks],
                                    regions=plan_controller(self.world) == "tau-balancing")
        image = spaces.Box(0, 255, (c.height, c.width, 3), np.uint8)
        self.observation_space = {"percept": self.layout.space(), "image": image,
                                  "dict": spaces.Dict({"image": image,
                                                       "percept": self.layout.space()})
                                  }[s.observation]
        spec = RoverSpec()
        self._drive = spec.drive(DriveLimits())
        # normalised (the env checker's advice): the action times ``action_scale``; ``u_max``
        # is given at scale 1 and, a curvature, divides by the world's scale as the strategy's
        # curvatures do (the wheel-speed limit is the rover's own and does not scale)
        w = self._drive.limits.max_wheel_speed_rad_s
        self.action_scale = np.array([w, w] if s.action == "wheels"
                                     else [s.u_max / self.world.scale], float)
        self.action_space = spaces.Box(-1.0, 1.0, self.action_scale.shape, np.float32)
        start, goal = np.asarray(self.world.start.mean, float), np.asarray(self.world.goal.line)
        axis = goal.mean(axis=0) - start
        self._origin_axis = (tuple(start.tolist()), tuple((axis / np.linalg.norm(axis)).tolist()))
        self._simulation = KinematicSimulation if s.dynamics == "kinematic" else Simulation
        self._run: TrialRun | None = None
        self._obs: Any = None
        self._first = True
        self.episode_seed: int | None = None
        self.episode_calibration: dict[str, float] = {}

    # -- the Gymnasium API --------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[Any, dict[str, Any]]:
        """Start the episode's trial: seed ``seed``, else (first reset) the ``seed`` kwarg,
        else one drawn from the environment's ``np_random``."""
        if seed is None and self._first:
            seed = self.settings.seed
        super().reset(seed=seed)
        self._first = False
        self._close_run()
        self.episode_seed = (int(seed) if seed is not None
                             else int(self.np_random.integers(0, 2**31 - 1)))
        self.episode_calibration = self.settings.calibration(self.episode_seed)
        self._run = Trial(replace(self.config, seed=self.episode_seed,
                                  **self.episode_calibration)).start(self._simulation)
        self._obs = self._observe()
        return self._copy(self._obs), self._info()

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        run = self._run
        if run is None or run.done:
            raise RuntimeError("loomlab env: call reset() before step() (the episode has "
                               "ended or never started)")
        a = self._check_action(action)
        s0 = self._progress(run.pose)
        command = a * self.action_scale
        if self.settings.action == "wheels":
            run.act(wheels=(float(command[0]), float(command[1])))
        else:
            run.act(u=float(command[0]))
        if not run.done:
            self._obs = self._observe()
            if run.ending is not None:  # a terminal tick: logged with the supervisor's command
                run.act()
        outcome = run.result.outcome if run.done and run.result is not None else None
        s = self.settings
        effort = float(np.mean(a ** 2))
        reward = (s.progress_weight * (self._progress(run.pose) - s0)
                  - s.collision_penalty * (outcome == "collision") - s.effort_weight * effort)
        info = self._info()
        if run.done:
            info["outcome"] = outcome
            info["metrics"] = dict(run.result.metrics) if run.result is not None else {}
        return (self._copy(self._obs), float(reward), outcome in TERMINAL,
                outcome == "timeout", info)

    def render(self) -> np.ndarray | None:
        """The camera frame with the vision overlay (``render_view="camera"``) or the
        top-down map (``"map"``), as an RGB ``uint8`` array; ``None`` without
        ``render_mode="rgb_array"``."""
        if self.render_mode is None or self._run is None:
            return None
        run = self._run
        if self.settings.render_view == "map":
            return draw_map(self.world, [v.log.pose for v in run.vehicles])
        rgb = run.frame.rgb
        draw = getattr(run.subject.perceiver, "overlay", None)
        return np.array(draw(rgb) if callable(draw) else rgb, np.uint8)

    def close(self) -> None:
        """Disconnect the episode's PyBullet client (harmless when called again)."""
        self._close_run()
        super().close()

    # -- helpers ------------------------------------------------------------------------------

    @property
    def trial_run(self) -> TrialRun | None:
        """The episode's trial (its logs, and at the end its ``result``)."""
        return self._run

    def _close_run(self) -> None:
        if self._run is not None:
            self._run.close()
            self._run = None

    def _check_action(self, action: Any) -> np.ndarray:
        """The action as floats, or ``ValueError`` naming it; a bad action ends the episode
        (its client is closed)."""
        try:
            a = np.asarray(action, dtype=float).reshape(self.action_space.shape)
        except (TypeError, ValueError):
            a = None
        if a is None or not all(abs(x) <= 1.0 for x in a.tolist()):  # NaN fails too
            self._close_run()
            raise ValueError(
                f"loomlab env: action {action!r} is not in the action space {self.action_space}"
                f" ({self.settings.action} / {self.action_scale.tolist()}: finite, within "
                f"[-1, 1]); the episode is closed, call reset()")
        return a

    def _observe(self) -> Any:
        run = self._run
        assert run is not None
        kind = self.settings.observation
        if kind == "percept":
            return self.layout.encode(run.percept)
        image = np.array(run.frame.rgb, np.uint8)
        if kind == "image":
            return image
        return {"image": image, "percept": self.layout.encode(run.percept)}

    @staticmethod
    def _copy(obs: Any) -> Any:
        if isinstance(obs, dict):
            return {k: v.copy() for k, v in obs.items()}
        return obs.copy()

    def _progress(self, pose: Any) -> float:
        """Distance (m) along the corridor's start-to-goal axis."""
        (ox, oy), (ax, ay) = self._origin_axis
        return (pose.x - ox) * ax + (pose.y - oy) * ay

    def supervisor_action(self, u: float) -> np.ndarray:
        """Curvature ``u`` (1/m) as an action (normalised, clipped to [-1, 1])."""
        if self.settings.action == "wheels":
            command = np.asarray(self._drive.command(self.config.drive_speed, u).wheel_target)
        else:
            command = np.array([u])
        return np.clip(command / self.action_scale, -1.0, 1.0).astype(np.float32)

    def _info(self) -> dict[str, Any]:
        run = self._run
        assert run is not None
        pose = run.pose
        v = run.subject
        return {"t": run.t, "pose": np.array([pose.x, pose.y, pose.theta]),
                "mode": controller_mode(v.controller),
                "supervisor_action": self.supervisor_action(run.suggested),
                "clearance_m": float(run.trial.task.clearance(v.rover, pose.position)),
                "progress_m": self._progress(pose), "seed": self.episode_seed,
                **({"calibration_error": dict(self.episode_calibration)}
                   if self.settings.calibration_ranges else {})}

