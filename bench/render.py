"""Rover benchmark: camera render time at three sizes, physics rate, drive accuracy.

Run from the repo root: ``.venv/bin/python bench/render.py [--world NAME] [--egl] [--repeats N]``.

Renders the forward camera of a rover standing at the world's start pose in the default world
(``worlds``; a textured plane with boxes and cylinders when the worlds package is missing),
with TinyRenderer. Prints one JSON line:

- ``render_ms_160x120``, ``render_ms_320x240``, ``render_ms_640x480``: median ms per frame
  (RGB only) of the whole scene drawn by TinyRenderer, over ``--repeats`` rounds of 10 frames
  each;
- ``render_ms_160x120_trial`` (and the other sizes): the same as a trial's camera renders it,
  with the scene's view-frustum culler and the ground drawn in numpy
  (:mod:`robots.ground_render`); ``null`` for the fallback scene;
  ``render_cpu_ms_320x240_trial``: that figure in this thread's CPU time (less inflated by
  other users of the machine);
- ``physics_steps_per_s``: rover steps (apply wheels + ``stepSimulation`` + odometry) per second
  of wall time in the same scene, median over the rounds;
- ``straight_pose_error_pct``: odometry position error after 5 m at 1 m/s on flat ground, as a
  percentage of the distance, and ``straight_heading_error_deg``;
- ``circle_radius_error_pct``: |fitted radius - 1/u| / (1/u) for u = 1 /m at 0.5 m/s;
- ``render_ms_320x240_egl`` with ``--egl`` (EGL plugin, if it loads);
- ``scene``: which scene was rendered; ``load_average_1min`` at the end.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pybullet as pb

from robots.camera import Camera, CameraConfig, CameraIntrinsics, RigidPose, enable_egl
from robots.culling import FrustumCuller
from robots.odometry import Pose2D
from robots.rover import Rover, add_flat_ground

log = logging.getLogger("bench.render")
SIZES = ((160, 120), (320, 240), (640, 480))


def fallback_scene(client: int) -> Pose2D:
    """A textured plane with boxes and cylinders (generated, seeded); returns the start pose."""
    rng = np.random.default_rng(7)
    ground = add_flat_ground(client)
    tiles = rng.integers(60, 200, size=(64, 64, 3), dtype=np.uint8)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ground.png"
        iio.imwrite(path, np.kron(tiles, np.ones((4, 4, 1), dtype=np.uint8)))
        tex = pb.loadTexture(str(path), physicsClientId=client)
    pb.changeVisualShape(ground, -1, textureUniqueId=tex, physicsClientId=client)
    for _ in range(40):
        x, y = rng.uniform(2.0, 30.0), rng.uniform(-6.0, 6.0)
        colour = [*rng.uniform(0.2, 0.8, 3).tolist(), 1.0]
        if rng.random() < 0.5:
            vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[0.3, 0.3, 0.5], rgbaColor=colour,
                                       physicsClientId=client)
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.3, 0.3, 0.5],
                                          physicsClientId=client)
        else:
            vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=0.2, length=3.0,
                                       rgbaColor=colour, physicsClientId=client)
            col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=0.2, height=3.0,
                                          physicsClientId=client)
        pb.createMultiBody(0.0, col, vis, basePosition=[x, y, 0.5], physicsClientId=client)
    return Pose2D(0.0, 0.0, 0.0)


def build(client: int, world_name: str | None) -> tuple[str, Pose2D, FrustumCuller | None]:
    """Build the world (or the fallback scene); returns (scene name, start pose, the scene's
    culler as a trial makes it, or None for the fallback scene)."""
    try:
        from worlds.loader import DEFAULT_WORLD, load_world
        from worlds.scene import build_scene
    except ImportError as exc:
        log.warning("worlds package unavailable (%s); using the fallback scene", exc)
        return "fallback-plane-boxes-cylinders", fallback_scene(client), None
    world = load_world(world_name or DEFAULT_WORLD)
    scene = build_scene(world, client)
    x, y, heading = world.start.pose()
    return world.name, Pose2D(x, y, heading), FrustumCuller(client, scene.spheres,
                                                            ground=scene.ground)


def time_renders(client: int, camera: Camera, pose: RigidPose, frames: int,
                 clock: Callable[[], float] = time.perf_counter) -> float:
    """Mean ms per frame over ``frames`` renders along a short path (after one warm-up), by
    ``clock`` (wall time by default)."""
    camera.render(client, pose)  # warm-up
    t0 = clock()
    for i in range(frames):
        p = RigidPose(pose.position + pose.rotation @ np.array([0.01 * i, 0.0, 0.0]),
                      pose.quaternion)
        camera.render(client, p, t=i / 30.0)
    return 1000.0 * (clock() - t0) / frames


@contextlib.contextmanager
def stdout_to_stderr():
    """Send C-level stdout (the EGL plugin's banner) to stderr, keeping stdout for the JSON."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def drive_accuracy() -> dict[str, float]:
    """Straight-line odometry error and circle radius error on flat ground."""
    c = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=c)
        add_flat_ground(c)
        rover = Rover(c, Pose2D(0.0, 0.0, 0.0))
        rover.command(1.0, 0.0)
        while math.hypot(*rover.true_pose().position) < 5.0:
            rover.step()
        true, odo = rover.true_pose(), rover.odometry
        d = math.hypot(true.x, true.y)
        straight = 100.0 * math.hypot(odo.x - true.x, odo.y - true.y) / d
        heading = math.degrees(abs(math.remainder(odo.theta - true.theta, 2 * math.pi)))
        rover.remove()
        rover = Rover(c, Pose2D(0.0, 0.0, 0.0))
        v, u = 0.5, 1.0
        rover.command(v, u)
        pts = []
        while rover.time < 1.0 + 2 * math.pi / (v * u):
            rover.step()
            if rover.time > 1.0:
                pts.append(rover.true_pose().position)
        p = np.array(pts)
        sol = np.linalg.lstsq(np.c_[2 * p, np.ones(len(p))], (p**2).sum(1), rcond=None)[0]
        radius = math.sqrt(sol[2] + sol[:2] @ sol[:2])
        return {
            "straight_pose_error_pct": round(straight, 4),
            "straight_heading_error_deg": round(heading, 4),
            "circle_radius_error_pct": round(100.0 * abs(radius * u - 1.0), 4),
        }
    finally:
        pb.disconnect(physicsClientId=c)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default=None, help="world name (default: the default world)")
    parser.add_argument("--repeats", type=int, default=3, help="rounds per figure (median)")
    parser.add_argument("--egl", action="store_true", help="also time the EGL renderer")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)

    result: dict[str, object] = {}
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
        scene, start, culler = build(client, args.world)
        result["scene"] = scene
        rover = Rover(client, start)
        for _ in range(30):
            rover.step()
        pose = rover.body_pose()
        for w, h in SIZES:
            config = CameraConfig(intrinsics=CameraIntrinsics.from_fov(w, h, 60.0))
            cam, trial_cam = Camera(config), Camera(config, culler=culler)
            ms, trial_ms, trial_cpu = [], [], []
            for _ in range(args.repeats):  # alternating, so that load hits both alike
                if culler is not None:
                    culler.show_all()
                ms.append(time_renders(client, cam, pose, 10))
                if culler is not None:
                    trial_ms.append(time_renders(client, trial_cam, pose, 10))
                    trial_cpu.append(time_renders(client, trial_cam, pose, 10,
                                                  time.thread_time))
            result[f"render_ms_{w}x{h}"] = round(statistics.median(ms), 2)
            result[f"render_ms_{w}x{h}_trial"] = (round(statistics.median(trial_ms), 2)
                                                 if trial_ms else None)
            if (w, h) == (320, 240):
                result["render_cpu_ms_320x240_trial"] = (
                    round(statistics.median(trial_cpu), 2) if trial_cpu else None)
        if culler is not None:
            culler.show_all()
        rates = []
        rover.command(1.0, 0.2)
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            for _ in range(2400):
                rover.step()
            rates.append(2400 / (time.perf_counter() - t0))
        result["physics_steps_per_s"] = round(statistics.median(rates))
        result["physics_rate_hz"] = round(1.0 / rover.dt, 3)
    finally:
        pb.disconnect(physicsClientId=client)

    if args.egl:
        with stdout_to_stderr():
            c = pb.connect(pb.DIRECT)
            try:
                if enable_egl(c):
                    pb.setGravity(0.0, 0.0, -9.81, physicsClientId=c)
                    _, start, _ = build(c, args.world)
                    pose = RigidPose.from_planar(start.x, start.y, start.theta)
                    cam = Camera(CameraConfig(renderer="egl"))
                    ms = [time_renders(c, cam, pose, 10) for _ in range(args.repeats)]
                    result["render_ms_320x240_egl"] = round(statistics.median(ms), 2)
                else:
                    result["render_ms_320x240_egl"] = None
            finally:
                pb.disconnect(physicsClientId=c)

    result.update(drive_accuracy())
    result["load_average_1min"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
