"""The playback animation (trials.viewer.playback) against hand-worked timelines: which sample
each animation frame shows, the rover's and the rays' rotations through meshcat's own
quaternion maths, the trail's pieces and when each appears, which label and ray is visible at
every frame, which percept colours a ray, and the static first frame. No server."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import umsgpack

from contract.percept import LandmarkPercept, Percept
from tests.viewer_tree import node, properties
from trials.sim.stream import FrameSample, VehicleSample
from trials.viewer import AnimationBuilder, SceneRecorder, loom_colour, replay, synthetic_stream
from trials.viewer.recorder import _tree_module
from trials.viewer.scene import targets_of
from worlds.loader import load_world

FPS = 30


def _tracks(builder: AnimationBuilder) -> tuple[list, dict]:
    cmds = builder.commands(play=False)
    body = umsgpack.unpackb(next(c for c in cmds if c.kind == "set_animation").body)
    return cmds, {a["path"]: {t["name"]: t["keys"] for t in a["clip"]["tracks"]}
                  for a in body["animations"]}


def _at(keys: list[dict], frame: int):
    """The value of a step track at ``frame``: its last key at or before the frame."""
    before = [k for k in keys if k["time"] <= frame + 1e-9]
    assert before, f"no key at or before frame {frame}"
    return before[-1]["value"]


def _rotation(q_xyzw: list[float]) -> np.ndarray:
    """3x3 rotation of a three.js quaternion ``[x, y, z, w]`` (meshcat.transformations takes
    ``[w, x, y, z]``)."""
    _tree_module()  # imports meshcat without its pyzmq deprecation warning
    from meshcat import transformations as tf

    x, y, z, w = q_xyzw
    return tf.quaternion_matrix([w, x, y, z])[:3, :3]


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _samples(records: list, name: str = "follower") -> list[VehicleSample]:
    return [r for r in records if isinstance(r, VehicleSample) and r.vehicle == name]


@pytest.fixture(scope="module")
def slow_stream() -> list:
    """Samples at 20 Hz under a 30 fps animation: frame k shows sample floor(2k/3)."""
    return synthetic_stream("bamberger-corridor", duration_s=3.0, rate_hz=20.0, leader=False)


def test_each_frame_shows_the_latest_sample_at_or_before_it(slow_stream) -> None:
    """Hand-worked: frame k is at t = k/30, so it shows sample floor(k * 20 / 30) (the sample
    exactly at a frame's time included); the rover's rotation is Rz(theta) of that sample."""
    _, anim = _tracks(replay(slow_stream, AnimationBuilder(fps=FPS)))
    samples = _samples(slow_stream)
    pos = anim["/meshcat/rovers/follower"][".position"]
    quat = anim["/meshcat/rovers/follower"][".quaternion"]
    assert len(pos) == 3 * FPS + 1
    for k in range(len(pos)):
        s = samples[(2 * k) // 3]
        assert _at(pos, k) == pytest.approx([s.x, s.y, 0.0], abs=1e-12), k
        np.testing.assert_allclose(_rotation(_at(quat, k)), _rz(s.theta), atol=1e-9)
    assert {round(s.theta, 3) for s in samples} != {0.0}  # the path turns


def test_the_animation_starts_with_the_first_vehicle(slow_stream) -> None:
    """A leader whose samples start 1 s late: the animation still starts at the follower's
    first sample, and it runs to the last sample of either."""
    records = [r for r in synthetic_stream("bamberger-corridor", duration_s=2.0, leader=True)
               if not (isinstance(r, VehicleSample) and r.vehicle == "leader" and r.t < 1.0)]
    _, anim = _tracks(replay(records, AnimationBuilder(fps=FPS)))
    f = _samples(records)
    pos = anim["/meshcat/rovers/follower"][".position"]
    assert len(pos) == 2 * FPS + 1
    assert _at(pos, 0)[:2] == pytest.approx([f[0].x, f[0].y], abs=1e-12)
    lead = _samples(records, "leader")
    assert _at(anim["/meshcat/rovers/leader"][".position"], 0)[:2] == pytest.approx(
        [lead[0].x, lead[0].y], abs=1e-12)


def _hand_trail(samples: list[VehicleSample], step: float) -> list[tuple[float, float]]:
    pts: list[tuple[float, float]] = []
    for s in samples:
        if not pts or math.dist(pts[-1], (s.x, s.y)) >= step:
            pts.append((s.x, s.y))
    return pts


def test_the_trail_pieces_join_up_and_appear_when_reached() -> None:
    """The pieces, in order, share their end points and together are the whole trail (a point
    every ``trail_step_m``); a piece is hidden at frame 0 unless it starts there, and is shown
    no later than the frame at which its first new point is reached."""
    from trials.viewer import ViewOptions

    records = synthetic_stream("bamberger-corridor", duration_s=3.0, leader=False)
    options = ViewOptions(trail_step_m=0.1)
    cmds, anim = _tracks(replay(records, AnimationBuilder(options, fps=FPS)))
    rec = SceneRecorder()
    for c in cmds:
        rec.send(c)
    trails = node(rec, "/meshcat/trails/follower")
    pieces = []
    for j in sorted(trails, key=int):
        obj = umsgpack.unpackb(trails[j].object)["object"]
        arr = obj["geometries"][0]["data"]["attributes"]["position"]["array"]
        pieces.append((int(j), np.frombuffer(arr.data, np.float32).reshape(-1, 3)[:, :2]))
    assert len(pieces) >= 3
    for (_, a), (_, b) in zip(pieces, pieces[1:], strict=False):
        np.testing.assert_allclose(b[0], a[-1], atol=1e-6)  # joined
    samples = _samples(records)
    whole = np.vstack([pieces[0][1]] + [p[1:] for _, p in pieces[1:]])
    np.testing.assert_allclose(whole, _hand_trail(samples, 0.1), atol=1e-5)
    for n, (j, pts) in enumerate(pieces):
        keys = anim[f"/meshcat/trails/follower/{j}"][".visible"]
        new = pts[1] if n > 0 else pts[0]
        reached = next(i for i, s in enumerate(samples)
                       if abs(s.x - new[0]) < 1e-5 and abs(s.y - new[1]) < 1e-5)
        frame = round((samples[reached].t - samples[0].t) * FPS)
        on = next(k["time"] for k in keys if k["value"])
        assert on <= frame, (j, on, frame)
        assert _at(keys, 0) is (on == 0)
        assert all(_at(keys, k) for k in range(int(on), frame + 1))


@pytest.fixture(scope="module")
def switching():
    """A 6 s stream with a few primitives, its animation tracks and its samples."""
    records = synthetic_stream("bamberger-corridor", duration_s=6.0, leader=False)
    cmds, anim = _tracks(replay(records, AnimationBuilder(fps=FPS)))
    return records, cmds, anim, _samples(records)


def test_labels_and_rays_are_visible_exactly_while_their_primitive_is_active(switching) -> None:
    """Hand-worked per frame (30 Hz samples, 30 fps: frame k shows sample k): label j is shown
    iff the mode is the j-th primitive used; the ray to a feature iff the active primitive uses
    it -- at frame 0 too."""
    records, _, anim, samples = switching
    modes = list(dict.fromkeys(s.mode for s in samples))
    assert len(modes) >= 3
    features = {t for m in modes for t in targets_of(m)}
    for k, s in enumerate(samples):
        for j, mode in enumerate(modes):
            keys = anim[f"/meshcat/rovers/follower/labels/{j}"][".visible"]
            assert _at(keys, k) is (s.mode == mode), (k, mode)
        for target in features:
            keys = anim[f"/meshcat/rays/follower/{target}"][".visible"]
            assert _at(keys, k) is (target in targets_of(s.mode)), (k, target)


def test_a_ray_is_turned_and_stretched_from_the_camera_to_its_landmark(switching) -> None:
    """Position + R(quaternion) @ (scale, 0, 0) is the landmark at camera height, for every
    frame where the ray is in use (meshcat.transformations for the rotation)."""
    _, _, anim, samples = switching
    world = load_world("bamberger-corridor")
    checked = 0
    for target in {t for s in samples for t in targets_of(s.mode)}:
        tr = anim[f"/meshcat/rays/follower/{target}"]
        lm = world.landmarks_by_id[target].position
        for k in range(0, len(samples), 7):
            if target not in targets_of(samples[k].mode):
                continue
            p, q, sc = (np.array(_at(tr[f".{n}"], k)) for n in ("position", "quaternion",
                                                                 "scale"))
            end = p + _rotation(list(q)) @ np.array([sc[0], 0.0, 0.0])
            np.testing.assert_allclose(end, [lm[0], lm[1], 0.15], atol=1e-9)
            np.testing.assert_allclose(p[:2], [samples[k].x, samples[k].y], atol=1e-12)
            checked += 1
    assert checked > 10


def test_a_ray_takes_the_colour_of_the_percept_of_its_own_frame() -> None:
    """Percepts whose loom changes every frame: frame k's ray colour is that of the percept
    stamped at sample k's time (not the one before)."""
    records = synthetic_stream("bamberger-corridor", duration_s=2.0, leader=False)
    frames = [r for r in records if isinstance(r, FrameSample)]
    looms = np.linspace(-1.5, 1.5, len(frames))
    out, n = [], 0
    for r in records:
        if isinstance(r, FrameSample):
            lms = {lid: LandmarkPercept(lid, p.bearing, p.time_to_transit, float(looms[n]))
                   for lid, p in r.percept.landmarks.items()}
            r = replace(r, percept=Percept(t=r.t, speed=1.0, landmarks=lms))
            n += 1
        out.append(r)
    _, anim = _tracks(replay(out, AnimationBuilder(fps=FPS)))
    samples = _samples(out)
    target = targets_of(samples[0].mode)[0]
    colour = anim[f"/meshcat/rays/follower/{target}"][".material.color"]
    for k in range(0, len(samples), 5):
        if target in targets_of(samples[k].mode):
            assert _at(colour, k) == pytest.approx(list(loom_colour(looms[k])), abs=1e-6), k


def test_the_first_frame_is_drawn_before_play(switching) -> None:
    """Without pressing play the scene shows frame 0: the rover at its first pose and the first
    primitive's label, as static properties."""
    _, cmds, _, samples = switching
    rec = SceneRecorder()
    for c in cmds:
        rec.send(c)
    s = samples[0]
    rover = properties(rec, "/meshcat/rovers/follower")
    assert rover["position"] == pytest.approx([s.x, s.y, 0.0], abs=1e-12)
    np.testing.assert_allclose(_rotation(rover["quaternion"]), _rz(s.theta), atol=1e-9)
    assert properties(rec, "/meshcat/rovers/follower/labels/0")["visible"] is True
    assert properties(rec, "/meshcat/rovers/follower/labels/1")["visible"] is False
