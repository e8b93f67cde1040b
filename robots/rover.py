"""The physics rover: a differential-drive URDF in a PyBullet client.

Usage (one rover, a flat ground made in code)::

    import pybullet as pb
    from robots.rover import Rover, add_flat_ground
    from robots.odometry import Pose2D

    client = pb.connect(pb.DIRECT)
    add_flat_ground(client)
    rover = Rover(client, Pose2D(0.0, 0.0, 0.0))
    report = rover.command(1.0, 0.0)      # (v m/s, u 1/m) -> SaturationReport
    for _ in range(240):
        rover.step()                      # one physics step (applies wheels, steps, reads joints)
    rover.odometry, rover.true_pose()

Several rovers in one client: call :func:`step_rovers` (it steps the simulation once for all of
them) instead of each rover's :meth:`Rover.step`.

The wheels run in PyBullet's ``VELOCITY_CONTROL`` with the motor torque of :class:`DriveLimits`;
the wheel-velocity setpoints come from :class:`robots.drive.WheelRamp`, which applies the
acceleration limit per physics step. Odometry integrates the wheel joint angle increments of
each step (:class:`robots.odometry.WheelOdometry`), starting from the spawn pose. The physics
step is the client's ``fixedTimeStep`` (PyBullet's default 1/240 s); set it before spawning.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np
import pybullet as pb

from robots.camera import Camera, Frame, RigidPose, quat_to_matrix
from robots.drive import DriveCommands, DriveLimits, SaturationReport, WheelRamp
from robots.odometry import Odometry, OdometryNoise, Pose2D, WheelOdometry, wrap_angle
from robots.urdf import RoverSpec, urdf_path

logger = logging.getLogger(__name__)


class RoverError(ValueError):
    """A rover argument is invalid; the message names it and the reason."""


def add_flat_ground(
    client_id: int, friction: float = 1.0, rgba: Sequence[float] = (0.45, 0.42, 0.36, 1.0)
) -> int:
    """Add an infinite flat ground plane (z = 0) to a client and return its body id.

    For tests and benches before a world is loaded; worlds bring their own ground.
    """
    shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client_id)
    visual = pb.createVisualShape(
        pb.GEOM_BOX, halfExtents=[50.0, 50.0, 0.001], rgbaColor=list(rgba),
        visualFramePosition=[0.0, 0.0, -0.001], physicsClientId=client_id,
    )
    body = pb.createMultiBody(0.0, shape, visual, physicsClientId=client_id)
    pb.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client_id)
    return body


class Rover(DriveCommands):
    """A differential-drive rover under physics.

    Args:
        client_id: PyBullet client to spawn in.
        pose: start pose on the ground (the footprint origin under the axle midpoint).
        spec: geometry, masses and colours (default :class:`RoverSpec`; ``RoverSpec.leader()``
            for the marked leader).
        limits: wheel-speed, wheel-acceleration and motor-torque limits.
        odometry_noise: optional noise and bias on the odometry's ``v`` and ``ω``.
        rng: generator for the odometry noise (default ``default_rng(odometry_noise.seed)``).
        z: ground height at the start pose, m.
        t0: simulated time at spawning, s (a rover that enters a running simulation later
            starts its clock, and its odometry's, at the time it entered).
    """

    def __init__(
        self,
        client_id: int,
        pose: Pose2D | None = None,
        spec: RoverSpec | None = None,
        limits: DriveLimits | None = None,
        odometry_noise: OdometryNoise | None = None,
        rng: np.random.Generator | None = None,
        z: float = 0.0,
        t0: float = 0.0,
    ) -> None:
        if not pb.isConnected(physicsClientId=client_id):
            raise RoverError(f"client_id {client_id} is not a connected PyBullet client")
        self.client = int(client_id)
        self.spec = spec if spec is not None else RoverSpec()
        self.limits = limits if limits is not None else DriveLimits()
        start = pose if pose is not None else Pose2D(0.0, 0.0, 0.0)
        if not isinstance(start, Pose2D):
            raise RoverError(f"pose must be a robots.odometry.Pose2D, got {pose!r}")
        if not isinstance(self.spec, RoverSpec):
            raise RoverError(f"spec must be a RoverSpec, got {spec!r}")
        if not isinstance(self.limits, DriveLimits):
            raise RoverError(f"limits must be DriveLimits, got {limits!r}")
        if not math.isfinite(z):
            raise RoverError(f"z must be finite, got {z!r}")
        if not (math.isfinite(t0) and t0 >= 0.0):
            raise RoverError(f"t0 must be finite and >= 0, got {t0!r}")
        self.t0 = float(t0)
        self.drive = self.spec.drive(self.limits)
        self.dt = float(
            pb.getPhysicsEngineParameters(physicsClientId=self.client)["fixedTimeStep"]
        )
        if not self.dt > 0.0:
            raise RoverError(f"client {client_id} has a non-positive fixedTimeStep {self.dt}")
        urdf = urdf_path(self.spec)
        orn = pb.getQuaternionFromEuler([0.0, 0.0, start.theta])
        self.body = pb.loadURDF(
            str(urdf), basePosition=[start.x, start.y, z + 1e-4], baseOrientation=orn,
            physicsClientId=self.client,
        )
        joints = {
            pb.getJointInfo(self.body, j, physicsClientId=self.client)[1].decode(): j
            for j in range(pb.getNumJoints(self.body, physicsClientId=self.client))
        }
        self.wheel_joints = (joints["left_wheel_joint"], joints["right_wheel_joint"])
        info = pb.getDynamicsInfo(self.body, -1, physicsClientId=self.client)
        self._inertial_pos = np.asarray(info[3], dtype=float)
        self._inertial_orn = np.asarray(info[4], dtype=float)
        for j in self.wheel_joints:
            pb.changeDynamics(
                self.body, j, lateralFriction=self.spec.wheel_friction, rollingFriction=0.0,
                spinningFriction=0.0, physicsClientId=self.client,
            )
        slippery = [-1] + [j for name, j in joints.items() if name.endswith("_caster_joint")]
        for j in slippery:
            pb.changeDynamics(
                self.body, j, lateralFriction=self.spec.caster_friction, rollingFriction=0.0,
                spinningFriction=0.0, physicsClientId=self.client,
            )
        self._ramp = WheelRamp(self.limits)
        self._last_angles = self._wheel_angles()
        self.odometry_integrator = WheelOdometry(
            self.spec.wheel_radius, self.spec.track_width, pose=self.true_pose(), t=self.t0,
            noise=odometry_noise, rng=rng,
        )
        self.steps = 0
        self.last_report: SaturationReport = self.command(0.0, 0.0)
        self._apply(0.0, 0.0)

    # ---------------------------------------------------------------- commands and stepping

    def _apply(self, left: float, right: float) -> None:
        tau = self.limits.motor_torque_nm
        pb.setJointMotorControlArray(
            self.body, list(self.wheel_joints), pb.VELOCITY_CONTROL,
            targetVelocities=[left, right], forces=[tau, tau], physicsClientId=self.client,
        )

    def apply_controls(self) -> None:
        """Advance the acceleration ramp by one step and set the wheel motors (before stepping)."""
        self._apply(*self._ramp.advance(self.dt))

    def sense(self) -> Odometry:
        """Read the wheel joints after a physics step and update the odometry."""
        angles = self._wheel_angles()
        d_left = wrap_angle(angles[0] - self._last_angles[0])
        d_right = wrap_angle(angles[1] - self._last_angles[1])
        self._last_angles = angles
        self.steps += 1
        return self.odometry_integrator.update(d_left, d_right, self.dt)

    def step(self) -> Odometry:
        """One physics step of this rover alone: :meth:`apply_controls`, ``stepSimulation``,
        :meth:`sense`. With several rovers in a client use :func:`step_rovers`."""
        self.apply_controls()
        pb.stepSimulation(physicsClientId=self.client)
        return self.sense()

    # ---------------------------------------------------------------- state

    @property
    def time(self) -> float:
        """Simulated time, s: ``t0`` plus the steps since spawning."""
        return self.t0 + self.steps * self.dt

    @property
    def odometry(self) -> Odometry:
        """The latest odometry reading."""
        return self.odometry_integrator.reading

    def _wheel_angles(self) -> tuple[float, float]:
        states = pb.getJointStates(self.body, list(self.wheel_joints), physicsClientId=self.client)
        return float(states[0][0]), float(states[1][0])

    def wheel_speeds(self) -> tuple[float, float]:
        """Measured (left, right) wheel angular velocities, rad/s."""
        states = pb.getJointStates(self.body, list(self.wheel_joints), physicsClientId=self.client)
        return float(states[0][1]), float(states[1][1])

    def body_pose(self) -> RigidPose:
        """True 3-D pose of the body frame (footprint origin) in the world."""
        pos, orn = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        # PyBullet reports the centre-of-mass frame; remove the URDF inertial offset.
        inv_pos, inv_orn = pb.invertTransform(self._inertial_pos.tolist(),
                                              self._inertial_orn.tolist())
        p, q = pb.multiplyTransforms(pos, orn, inv_pos, inv_orn)
        return RigidPose(np.asarray(p), np.asarray(q))

    def true_pose(self) -> Pose2D:
        """True planar pose: footprint ``(x, y)`` and the heading of ``x_f`` projected on the
        ground."""
        pose = self.body_pose()
        r = quat_to_matrix(pose.quaternion)
        return Pose2D(float(pose.position[0]), float(pose.position[1]),
                      math.atan2(r[1, 0], r[0, 0]))

    def true_twist(self) -> tuple[float, float]:
        """True speed along ``x_f`` (m/s) and yaw rate (rad/s) of the chassis."""
        lin, ang = pb.getBaseVelocity(self.body, physicsClientId=self.client)
        th = self.true_pose().theta
        return (float(lin[0] * math.cos(th) + lin[1] * math.sin(th)), float(ang[2]))

    def render(self, camera: Camera) -> Frame:
        """Render ``camera`` (mounted on this rover) at the current true pose and time."""
        return camera.render(self.client, self.body_pose(), self.time)

    def remove(self) -> None:
        """Remove the rover's body from the client."""
        pb.removeBody(self.body, physicsClientId=self.client)


def step_rovers(rovers: Sequence[Rover]) -> list[Odometry]:
    """One physics step for several rovers sharing one client (the simulation is stepped once)."""
    if not rovers:
        return []
    clients = {r.client for r in rovers}
    if len(clients) != 1:
        raise RoverError(f"step_rovers needs rovers of one client, got clients {sorted(clients)}")
    for r in rovers:
        r.apply_controls()
    pb.stepSimulation(physicsClientId=rovers[0].client)
    return [r.sense() for r in rovers]
