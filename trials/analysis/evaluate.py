"""Accuracy of the loom estimator against exact geometry, on the rover's simulated cameras.

Used by ``bench/loom_accuracy.py`` and the corridor tests. The rover's cameras
(``robots.camera.Camera``) render a world's PyBullet scene (``worlds.scene.build_scene``) from
poses set directly along an exact-arc path (:func:`arc_path`), and the odometry given to the
estimator is that path (noise-free). Ground truth is ``vision.geometry.truth_landmark_percept``
and ``truth_leader_percept`` at the true pose.

A landmark counts as *in view* of a camera when its centre, at the camera's height, projects
inside the image at least ``margin_px`` from the left and right edges (the rover camera's own
projection, independent of the estimator).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contract.angles import wrap_angle
from robots.odometry import Odometry


@dataclass(frozen=True)
class LandmarkSample:
    """One landmark in one frame of one camera."""

    camera: str
    frame: int
    landmark: str
    tau_true: float
    in_view: bool
    valid: bool
    tau: float
    support: int
    lateral_true: float
    lateral: float | None


@dataclass
class RunResult:
    """Samples of a run plus the estimator's time per frame and camera (ms)."""

    samples: list[LandmarkSample] = field(default_factory=list)
    ms: dict[str, list[float]] = field(default_factory=dict)


def arc_path(n: int, v: float, u: float, x0: float = 0.0, y0: float = 0.0, theta0: float = 0.0,
             rate_hz: float = 30.0, t0: float = 0.0) -> list[Odometry]:
    """``n`` odometry readings at ``rate_hz`` along the exact arc of speed ``v`` (m/s) and
    curvature ``u`` (1/m) from ``(x0, y0, theta0)``."""
    from robots.kinematics import heading_from_angle, step_arc

    pos, head, th = np.array([x0, y0], float), heading_from_angle(theta0), float(theta0)
    out = []
    for k in range(n):
        out.append(Odometry(t0 + k / rate_hz, v, v * u, float(pos[0]), float(pos[1]), th))
        pos, head = step_arc(pos, head, v, u, 1.0 / rate_hz)
        th += v * u / rate_hz
    return out


def drifted(path: Sequence[Odometry], omega_bias: float) -> list[Odometry]:
    """The odometry a rover with a yaw-rate bias of ``omega_bias`` (rad/s) would report along
    ``path``: the turn rate reads ``ω + omega_bias`` and the pose is dead-reckoned with it from
    the path's first pose (exact arcs between readings)."""
    from robots.odometry import Pose2D, advance_pose

    if not path:
        return []
    first = path[0]
    pose = Pose2D(first.x, first.y, first.theta)
    out = [Odometry(first.t, first.v, first.omega + omega_bias, pose.x, pose.y, pose.theta)]
    for prev, odo in zip(path[:-1], path[1:], strict=True):
        dt = odo.t - prev.t
        ds = math.hypot(odo.x - prev.x, odo.y - prev.y)
        dth = wrap_angle(odo.theta - prev.theta) + omega_bias * dt
        pose = advance_pose(pose, ds, dth)
        out.append(Odometry(odo.t, odo.v, odo.omega + omega_bias, pose.x, pose.y, pose.theta))
    return out


def remembered_landmarks(world: Any) -> dict[str, tuple[float, float, float]]:
    """``id -> (x, y, radius)`` of a world's remembered landmarks."""
    return {lm.id: (float(lm.position[0]), float(lm.position[1]), float(lm.radius))
            for lm in world.landmarks if getattr(lm, "remembered", True)}


class CorridorRig:
    """A PyBullet client with a world's scene and the rover's cameras (``kinds``), each at its
    default mount unless ``mounts`` (kind -> ``robots.camera.CameraMount``) gives it."""

    def __init__(self, world: str = "test-corridor", kinds: Sequence[str] = ("forward",),
                 hfov_deg: float = 60.0, mounts: Mapping[str, Any] | None = None) -> None:
        import pybullet as pb

        from robots.camera import Camera, CameraConfig, CameraIntrinsics, CameraMount
        from robots.culling import FrustumCuller
        from worlds.loader import load_world
        from worlds.scene import build_scene

        self._pb = pb
        self.client = pb.connect(pb.DIRECT)
        self.world = load_world(world)
        self.scene = build_scene(self.world, self.client)
        # As a trial renders: culled scenery, the ground drawn in numpy (robots.ground_render).
        culler = FrustumCuller(self.client, self.scene.spheres, ground=self.scene.ground)
        intr = CameraIntrinsics.from_fov(320, 240, hfov_deg)
        mounts = dict(mounts or {})
        self.cameras = {k: Camera(CameraConfig(intrinsics=intr,
                                               mount=mounts.get(k) or getattr(CameraMount, k)()),
                                  culler=culler)
                        for k in kinds}
        self.landmarks = remembered_landmarks(self.world)
        self._leader: int | None = None
        self._leader_com = np.zeros(3)

    def close(self) -> None:
        """Disconnect the client."""
        if self.client is not None:
            self._pb.disconnect(physicsClientId=self.client)
            self.client = None  # type: ignore[assignment]

    def __enter__(self) -> CorridorRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def render(self, kind: str, odo: Odometry) -> np.ndarray:
        """RGB frame of camera ``kind`` at the pose of ``odo``."""
        from robots.camera import RigidPose

        return self.cameras[kind].render(self.client, RigidPose.from_planar(odo.x, odo.y,
                                                                            odo.theta), odo.t).rgb

    def add_leader(self) -> Any:
        """Load the shipped leader rover (orange, with its marker panel) as a fixed body;
        returns its ``RoverSpec``."""
        from robots.urdf import RoverSpec, urdf_path

        spec = RoverSpec.leader()
        pb = self._pb
        self._leader = pb.loadURDF(str(urdf_path(spec)), [0, 0, 0], useFixedBase=True,
                                   physicsClientId=self.client)
        self._leader_com = np.array(pb.getDynamicsInfo(self._leader, -1,
                                                       physicsClientId=self.client)[3])
        return spec

    def place_leader(self, x: float, y: float, theta: float) -> None:
        """Put the leader's body origin (footprint) at ``(x, y)`` with heading ``theta``.
        PyBullet places a base by its inertial frame, so the centre-of-mass offset is added."""
        if self._leader is None:
            raise RuntimeError("add_leader() first")
        c, s = math.cos(theta), math.sin(theta)
        com = self._leader_com
        pos = [x + c * com[0] - s * com[1], y + s * com[0] + c * com[1], com[2]]
        self._pb.resetBasePositionAndOrientation(
            self._leader, pos,
            self._pb.getQuaternionFromEuler([0, 0, theta], physicsClientId=self.client),
            physicsClientId=self.client)

    def in_view(self, kind: str, odo: Odometry, xy: tuple[float, float],
                margin_px: float = 3.0) -> bool:
        """Whether the point ``xy`` at the camera's height projects inside the image."""
        from robots.camera import RigidPose

        cam = self.cameras[kind]
        pose = RigidPose.from_planar(odo.x, odo.y, odo.theta)
        z = cam.mount.offset_m[2]
        cam_pt = cam.mount.world_to_camera(pose, [[xy[0], xy[1], z]])[0]
        if cam_pt[2] <= 0.0:
            return False
        u = cam.intrinsics.project(cam_pt)[0]
        return bool(margin_px <= u <= cam.intrinsics.width - 1 - margin_px)


def landmark_run(rig: CorridorRig, path: Sequence[Odometry], estimators: dict[str, Any],
                 skip: int = 10, frames: dict[str, list[np.ndarray]] | None = None,
                 odometry: Sequence[Odometry] | None = None) -> RunResult:
    """Run ``estimators`` (``camera kind -> LoomEstimator``; several may share a kind when named
    ``kind:label``) along ``path``; samples after the first ``skip`` frames.

    ``frames`` (``kind -> images``), when given, is used instead of rendering, and when empty
    lists are given they are filled with the rendered images. ``odometry``, when given, is what
    the estimators are told instead of the true ``path`` (e.g. :func:`drifted`); the truth the
    samples are scored against is always ``path``.
    """
    from vision.geometry import truth_landmark_percept

    res = RunResult(ms={name: [] for name in estimators})
    kinds = sorted({name.split(":")[0] for name in estimators})
    for k, odo in enumerate(path):
        heading = (math.cos(odo.theta), math.sin(odo.theta))
        for kind in kinds:
            if frames is not None and len(frames.get(kind, [])) > k:
                img = frames[kind][k]
            else:
                img = rig.render(kind, odo)
                if frames is not None:
                    frames.setdefault(kind, []).append(img)
            for name, est in estimators.items():
                if name.split(":")[0] != kind:
                    continue
                t0 = time.perf_counter()
                percept = est.update(img, odo if odometry is None else odometry[k])
                res.ms[name].append(1e3 * (time.perf_counter() - t0))
                if k < skip:
                    continue
                for lid, xyr in rig.landmarks.items():
                    truth = truth_landmark_percept(lid, (odo.x, odo.y), heading, odo.v, xyr[:2])
                    lp = percept.landmarks[lid]
                    res.samples.append(LandmarkSample(
                        name, k, lid, truth.time_to_transit,
                        rig.in_view(kind, odo, xyr[:2]), lp.valid, lp.time_to_transit,
                        lp.support, float(truth.lateral or 0.0), lp.lateral))
    return res


def tau_figures(samples: Iterable[LandmarkSample], tau_min: float = 0.3, tau_max: float = 5.0
                ) -> dict[str, float]:
    """``tau_median_rel_err`` (median of ``|τ̂ - τ| / τ`` over valid samples) and
    ``valid_fraction`` (valid / in view) over the samples in view with ``tau_min < τ <
    tau_max``, and the counts."""
    sel = [s for s in samples if s.in_view and tau_min < s.tau_true < tau_max]
    valid = [s for s in sel if s.valid]
    rel = [abs(s.tau - s.tau_true) / s.tau_true for s in valid]
    return {
        "tau_median_rel_err": float(np.median(rel)) if rel else float("nan"),
        "tau_p90_rel_err": float(np.percentile(rel, 90)) if rel else float("nan"),
        "valid_fraction": len(valid) / len(sel) if sel else float("nan"),
        "n_in_view": float(len(sel)),
    }


def leader_run(rig: CorridorRig, estimator: Any, follower: Sequence[Odometry],
               leader: Sequence[tuple[float, float, float, float]], skip: int = 0
               ) -> list[tuple[Any, Any]]:
    """Drive the follower along ``follower`` with the leader at ``leader[k] = (x, y, θ, v)``;
    pairs ``(percept.leader, truth_leader_percept)`` per frame after ``skip`` frames."""
    from vision.geometry import truth_leader_percept

    out = []
    for k, (odo, (xl, yl, thl, vl)) in enumerate(zip(follower, leader, strict=True)):
        rig.place_leader(xl, yl, thl)
        img = rig.render("forward", odo)
        p = estimator.update(img, odo)
        if k < skip:
            continue
        truth = truth_leader_percept((odo.x, odo.y), (math.cos(odo.theta), math.sin(odo.theta)),
                                     odo.v, (xl, yl), (math.cos(thl), math.sin(thl)), vl,
                                     odo.omega)
        out.append((p.leader, truth))
    return out


def leader_figures(pairs: Sequence[tuple[Any, Any]]) -> dict[str, float]:
    """``leader_alpha_median_err_deg``, ``leader_rx_median_rel_err`` over frames with a valid
    leader percept, and ``leader_valid_fraction`` over all frames."""
    valid = [(p, t) for p, t in pairs if p is not None and p.valid]
    a = [abs(math.degrees(wrap_angle(p.alpha - t.alpha))) for p, t in valid]
    r = [abs(p.r_x - t.r_x) / t.r_x for p, t in valid]
    return {
        "leader_alpha_median_err_deg": float(np.median(a)) if a else float("nan"),
        "leader_rx_median_rel_err": float(np.median(r)) if r else float("nan"),
        "leader_valid_fraction": len(valid) / len(pairs) if pairs else float("nan"),
    }
