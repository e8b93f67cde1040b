"""The live viewer (trials.viewer.live) into a SceneRecorder: the trail's chunks over many
updates, a ray shown again when its feature comes back, the label after a switch and at the
end, and the recorder's and the synthetic stream's own promises. No server."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import umsgpack

from tests.viewer_tree import node as _node
from tests.viewer_tree import properties
from tests.viewer_tree import property_list as _props
from trials.sim.stream import SwitchEvent, TrialSummary, VehicleSample, dispatch
from trials.viewer import MeshcatViewer, SceneRecorder, ViewOptions, replay, synthetic_stream
from trials.viewer.commands import set_object, set_property
from trials.viewer.elements import _unit_ray


class _Clock:
    """A wall clock that the test moves by hand."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _last(rec: SceneRecorder, path: str, key: str, default=None):
    return properties(rec, path).get(key, default)


def _label(rec: SceneRecorder, name: str = "follower") -> str:
    obj = umsgpack.unpackb(_node(rec, f"/meshcat/rovers/{name}/label").object)["object"]
    return obj["textures"][0]["text"]


def _feed(viewer: MeshcatViewer, records: list, clock: _Clock, dt: float) -> None:
    for r in records:
        if isinstance(r, TrialSummary):
            continue
        dispatch(viewer, r)
        if isinstance(r, VehicleSample):
            clock.t += dt


def test_the_live_trail_chunks_hold_every_segment_of_the_path() -> None:
    """A trail point per sample over several chunks, an update (with the trail) after every
    sample: every pair of consecutive trail points is a segment of some drawn chunk, and the
    chunks hold exactly the rover's positions."""
    records = synthetic_stream("bamberger-corridor", duration_s=20.0, leader=False)
    rec = SceneRecorder()
    clock = _Clock()
    viewer = MeshcatViewer(channel=rec, clock=clock, options=ViewOptions(trail_step_m=1e-4))
    _feed(viewer, records, clock, dt=1.0)
    viewer.flush()
    assert viewer.failed is None
    path = [(s.x, s.y) for s in records if isinstance(s, VehicleSample)]
    chunks = _node(rec, "/meshcat/trails/follower")
    assert len(chunks) >= 3
    segments: set[tuple] = set()
    points: set[tuple] = set()
    for child in chunks.values():
        obj = umsgpack.unpackb(child.object)["object"]
        arr = obj["geometries"][0]["data"]["attributes"]["position"]["array"]
        pts = [tuple(np.round(p, 4)) for p in
               np.frombuffer(arr.data, np.float32).reshape(-1, 3)[:, :2].astype(float)]
        points.update(pts)
        segments.update(zip(pts, pts[1:], strict=False))
    want = [tuple(np.round(np.float32(p).astype(float), 4)) for p in path]
    assert points == set(want)
    missing = [k for k, seg in enumerate(zip(want, want[1:], strict=False))
               if seg not in segments]
    assert not missing, f"segments after points {missing[:5]} are not drawn"


def _with_modes(records: list, modes: list[str]) -> list:
    """``records`` with the follower's samples split in equal runs of ``modes``."""
    n = sum(isinstance(r, VehicleSample) and r.vehicle == "follower" for r in records)
    out, i = [], 0
    for r in records:
        if isinstance(r, VehicleSample) and r.vehicle == "follower":
            r = replace(r, mode=modes[min(i * len(modes) // n, len(modes) - 1)])
            i += 1
        out.append(r)
    return out


def test_a_ray_is_shown_again_when_its_feature_comes_back() -> None:
    """``u_d[b,c] -> u_d[c,d] -> u_d[b,c]``: at the end the rays to b and c are visible and
    the ray to d, used in the middle, is hidden."""
    from trials.sim.stream import SwitchEvent as Switch

    base = [r for r in synthetic_stream("bamberger-corridor", duration_s=3.0, leader=False)
            if not isinstance(r, Switch)]
    records = _with_modes(base, ["u_d[b,c]", "u_d[c,d]", "u_d[b,c]"])
    rec = SceneRecorder()
    clock = _Clock()
    viewer = MeshcatViewer(channel=rec, clock=clock)
    _feed(viewer, records, clock, dt=0.1)
    viewer.flush()
    assert viewer.failed is None
    seen = {t: _last(rec, f"/meshcat/rays/follower/{t}", "visible", True) for t in "bcd"}
    assert seen == {"b": True, "c": True, "d": False}


def test_a_switch_relabels_the_rover_and_the_end_tells_the_outcome() -> None:
    """A switch without a new sample shows the new primitive; closing with a summary shows
    the outcome and the end time."""
    records = synthetic_stream("bamberger-corridor", duration_s=0.5, leader=False)
    rec = SceneRecorder()
    viewer = MeshcatViewer(channel=rec, clock=_Clock())
    _feed(viewer, records, _Clock(), dt=0.0)
    viewer.flush()
    last = [r for r in records if isinstance(r, VehicleSample)][-1]
    assert _label(rec) == f"follower: {last.mode}"
    viewer.switch(SwitchEvent(last.t, "follower", last.mode, "u_c[pole]", "test"))
    viewer.flush()
    assert _label(rec) == "follower: u_c[pole]"
    viewer.close(TrialSummary(12.34, "collision", {}))
    text = _label(rec)
    assert "u_c[pole]" in text and "collision" in text and "12.3" in text


def test_the_recorder_keeps_the_servers_tree_semantics() -> None:
    """As the MeshCat server's scene tree: a set_object replaces the object and drops the old
    properties; a delete removes the subtree (and the root delete everything)."""
    rec = SceneRecorder()
    rec.send(set_object("/meshcat/a/b", _unit_ray()))
    rec.send(set_property("/meshcat/a/b", "visible", False))
    rec.send(set_object("/meshcat/a/b", _unit_ray()))
    assert _props(rec, "/meshcat/a/b") == []
    rec.send(set_object("/meshcat/a/c", _unit_ray()))
    from trials.viewer.commands import delete

    rec.send(delete("/meshcat/a/b"))
    assert set(_node(rec, "/meshcat/a")) == {"c"}
    rec.send(delete("/meshcat"))
    assert list(_node(rec, "/meshcat")) == []


def test_the_synthetic_stream_drives_its_documented_path() -> None:
    """Samples at every tick from 0 to the duration inclusive (the summary at the end); the
    heading is the path's tangent; the leader drives the same path ahead of the follower."""
    duration, rate = 4.0, 30.0
    records = synthetic_stream("bamberger-corridor", duration_s=duration, rate_hz=rate)
    f = [r for r in records if isinstance(r, VehicleSample) and r.vehicle == "follower"]
    lead = [r for r in records if isinstance(r, VehicleSample) and r.vehicle == "leader"]
    assert [s.t for s in f] == [i / rate for i in range(int(duration * rate) + 1)]
    assert isinstance(records[-1], TrialSummary) and records[-1].t == f[-1].t
    xy = np.array([(s.x, s.y) for s in f])
    d = np.diff(xy, axis=0)
    tangent = np.arctan2(d[:, 1], d[:, 0])  # of each chord, the heading at its midpoint
    mid = np.array([0.5 * (a.theta + b.theta) for a, b in zip(f, f[1:], strict=False)])
    np.testing.assert_allclose(tangent, mid, atol=1e-3)
    assert np.ptp(tangent) > 0.1  # it does turn
    for a, b in zip(f, lead, strict=True):
        assert b.x > a.x + 1.0
        ahead = math.dist((a.x, a.y), (b.x, b.y))
        assert 2.0 < ahead < 3.0


def test_replay_closes_its_sink_exactly_once() -> None:
    """With or without a summary in the records, the sink is closed once (with the summary or
    None)."""
    closes: list = []

    class Sink:
        def start(self, meta) -> None: ...
        def vehicle(self, sample) -> None: ...
        def frame(self, sample) -> None: ...
        def switch(self, event) -> None: ...

        def close(self, summary) -> None:
            closes.append(summary)

    records = synthetic_stream("bamberger-corridor", duration_s=0.2, leader=False)
    replay(records, Sink())
    assert closes == [records[-1]]
    closes.clear()
    replay(records[:-1], Sink())
    assert closes == [None]


def test_the_final_flush_draws_the_trail_up_to_the_rover() -> None:
    """Updates closer together than the trail period send no trail, but the final flush does:
    afterwards the drawn trail ends at the rover's last position."""
    records = synthetic_stream("bamberger-corridor", duration_s=1.0, leader=False)
    rec = SceneRecorder()
    clock = _Clock()
    viewer = MeshcatViewer(channel=rec, clock=clock, rate_hz=60.0)
    _feed(viewer, records, clock, dt=1 / 60)  # 0.5 s of wall time: a couple of trail updates
    viewer.flush()
    last = [r for r in records if isinstance(r, VehicleSample)][-1]
    chunks = _node(rec, "/meshcat/trails/follower")
    obj = umsgpack.unpackb(chunks[max(chunks, key=int)].object)["object"]
    arr = obj["geometries"][0]["data"]["attributes"]["position"]["array"]
    end = np.frombuffer(arr.data, np.float32).reshape(-1, 3)[-1, :2]
    step = ViewOptions().trail_step_m
    assert math.dist(end, (last.x, last.y)) < step + 1e-6
