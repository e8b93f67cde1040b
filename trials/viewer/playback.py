"""Playback: :class:`AnimationBuilder`, a :class:`~trials.sim.stream.TrialSink` that keeps the
stream and turns it into a MeshCat animation (time slider, play / pause / reset in the
viewer's "Animations" panel), sent to a server or written as one self-contained HTML file."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from contract.percept import Percept
from trials.sim.stream import FrameSample, SwitchEvent, TrialMeta, TrialSummary, VehicleSample
from trials.viewer.channel import START_TIMEOUT_S
from trials.viewer.commands import (
    _ROOT,
    Command,
    _import_meshcat,
    _pack,
    _split,
    delete,
    set_object,
    set_property,
)
from trials.viewer.elements import _ray_yaw_length, _unit_ray, _yaw_quaternion
from trials.viewer.errors import ViewerError
from trials.viewer.recorder import SceneRecorder
from trials.viewer.scene import ViewOptions, _Scene, _trail_line, ray_segments

#: Frames per second of a playback animation.
ANIMATION_FPS = 30
#: Trial time (s) covered by one piece of an animated trail.
TRAIL_PIECE_S = 0.5
_ANIMATION_NODE = "/loomlab_animation"  # where the set_animation command goes


class AnimationBuilder:
    """A trial sink that keeps the stream (poses, percepts, modes; not the images) and builds a
    MeshCat animation of it at ``fps`` frames per second of trial time.

    The animation holds: each rover's pose; its trail, growing as it drives; the rays of its
    active primitive with their loom colours (each ray shown only while its feature is in use);
    the label of the active primitive. :meth:`commands` gives the MeshCat commands,
    :meth:`static_html` one self-contained HTML file, :meth:`send_to` sends them to a server.
    """

    def __init__(self, options: ViewOptions | None = None, fps: int = ANIMATION_FPS) -> None:
        if not (isinstance(fps, int) and 1 <= fps <= 120):
            raise ViewerError(f"animation fps must be an integer in [1, 120], got {fps!r}")
        self.options = options or ViewOptions()
        self.fps = fps
        self.meta: TrialMeta | None = None
        self.summary: TrialSummary | None = None
        self.samples: dict[str, list[VehicleSample]] = {}
        self.percepts: dict[str, list[Percept]] = {}

    # -- TrialSink -------------------------------------------------------------------------

    def start(self, meta: TrialMeta) -> None:
        self.meta = meta
        self.samples = {name: [] for name in meta.vehicles}
        self.percepts = {name: [] for name in meta.vehicles}

    def vehicle(self, sample: VehicleSample) -> None:
        self.samples.setdefault(sample.vehicle, []).append(sample)

    def frame(self, sample: FrameSample) -> None:
        self.add_percept(sample.vehicle, sample.percept)

    def add_percept(self, vehicle: str, percept: Percept) -> None:
        """A percept without its frame (e.g. read from a recording)."""
        self.percepts.setdefault(vehicle, []).append(percept)

    def switch(self, event: SwitchEvent) -> None:
        pass  # the modes come with the vehicle samples

    def close(self, summary: TrialSummary | None) -> None:
        self.summary = summary

    # -- building --------------------------------------------------------------------------

    def commands(self, play: bool = True) -> list[Command]:
        """Every command of the scene and the animation (the ``set_animation`` last).

        Raises:
            ValueError: no :class:`TrialMeta` or no vehicle sample was seen.
        """
        _import_meshcat()
        from meshcat.animation import Animation
        from meshcat.path import Path as McPath

        if self.meta is None:
            raise ValueError("the stream has no trial metadata (TrialMeta), nothing to show")
        names = [n for n in self.meta.vehicles if self.samples.get(n)]
        if not names:
            raise ValueError("the stream has no vehicle samples, nothing to animate")
        scene = _Scene(self.meta, self.options)
        cmds = scene.setup_commands()
        t0 = min(self.samples[n][0].t for n in names)
        t1 = max(self.samples[n][-1].t for n in names)
        n_frames = int(math.floor((t1 - t0) * self.fps + 1e-9)) + 1
        frame_t = t0 + np.arange(n_frames) / self.fps
        anim = Animation(default_framerate=self.fps)

        def clip(path: str) -> Any:
            return anim.at_frame(_PathVis(McPath(_split(path))), 0).get_clip()

        # Per vehicle and frame: the index of the latest sample at or before the frame.
        index = {}
        for n in names:
            ts = np.array([s.t for s in self.samples[n]])
            index[n] = np.clip(np.searchsorted(ts, frame_t + 1e-9, side="right") - 1, 0,
                               len(ts) - 1)
        for n in names:
            samples = self.samples[n]
            c = clip(f"{_ROOT}/rovers/{n}")
            for k, i in enumerate(index[n]):
                s = samples[i]
                c.set_property(k, "position", "vector3", [s.x, s.y, 0.0])
                c.set_property(k, "quaternion", "quaternion", _yaw_quaternion(s.theta))
            cmds += self._trail(n, samples, index[n], clip, scene)
            cmds += self._labels(n, samples, index[n], clip, scene)
        cmds += self._rays(names, index, clip, scene)
        cmds += _first_frame(anim)
        cmds.append(Command("set_animation", _ANIMATION_NODE, _pack({
            "type": "set_animation", "path": "", "animations": anim.lower(),
            "options": {"play": bool(play), "repetitions": 1}})))
        return cmds

    def _trail(self, name: str, samples: list[VehicleSample], index: np.ndarray,
               clip: Callable[[str], Any], scene: _Scene) -> list[Command]:
        """The path in pieces of ``TRAIL_PIECE_S`` of trial time, each shown from the frame its
        first point is reached (three.js cannot animate a line's drawn length)."""
        pts: list[tuple[float, float]] = []
        upto = np.zeros(len(samples), int)  # trail points reached at sample i
        for i, s in enumerate(samples):
            scene.extend_trail(pts, s.x, s.y)
            upto[i] = len(pts)
        if len(pts) < 2:
            return []
        reached = upto[index]  # per frame
        per_piece = max(1, int(round(TRAIL_PIECE_S * self.fps)))
        cmds = []
        start = 0  # first point of the next piece
        for j, k0 in enumerate(range(0, len(index), per_piece)):
            k1 = min(k0 + per_piece, len(index)) - 1
            end = int(reached[k1])
            if end - start < 1:
                continue
            piece = pts[max(start - 1, 0):end]
            if len(piece) < 2:
                continue
            path = f"{_ROOT}/trails/{name}/{j}"
            cmds.append(set_object(path, _trail_line(name, piece)))
            c = clip(path)
            if k0 > 0:
                c.set_property(0, "visible", "boolean", False)
            c.set_property(k0, "visible", "boolean", True)
            start = end
        return cmds

    def _labels(self, name: str, samples: list[VehicleSample], index: np.ndarray,
                clip: Callable[[str], Any], scene: _Scene) -> list[Command]:
        """One label per primitive the vehicle used, visible while it is active."""
        modes = [samples[i].mode for i in index]
        cmds = []
        for j, mode in enumerate(dict.fromkeys(modes)):
            path = f"{_ROOT}/rovers/{name}/labels/{j}"
            cmds += scene.label_commands(path, name, mode)
            _visibility(clip(path), [m == mode for m in modes])
        return cmds

    def _rays(self, names: Sequence[str], index: Mapping[str, np.ndarray],
              clip: Callable[[str], Any], scene: _Scene) -> list[Command]:
        """Per (vehicle, feature) a unit segment along x, placed, turned and stretched from the
        camera to the feature, coloured by loom, visible while the feature is in use."""
        cmds: list[Command] = []
        percept_t = {n: np.array([p.t for p in self.percepts.get(n, [])]) for n in names}
        rays: dict[tuple[str, str], dict[int, tuple]] = {}
        n_frames = len(next(iter(index.values())))
        for k in range(n_frames):
            for n in names:
                st = scene.states[n]
                st.sample = self.samples[n][index[n][k]]
                st.mode = st.sample.mode
                pts = percept_t[n]
                j = int(np.searchsorted(pts, st.sample.t + 1e-9, side="right")) - 1
                st.percept = self.percepts[n][j] if j >= 0 else None
            for n in names:
                for target, a, b, rgb in ray_segments(scene.world, scene.states, n):
                    rays.setdefault((n, target), {})[k] = (a, b, rgb)
        for (n, target), frames in rays.items():
            path = f"{_ROOT}/rays/{n}/{target}"
            cmds.append(set_object(path, _unit_ray()))
            c = clip(path)
            _visibility(c, [k in frames for k in range(n_frames)])
            for k, (a, b, rgb) in frames.items():  # in frame order
                yaw, length = _ray_yaw_length(a, b)
                c.set_property(k, "position", "vector3", [float(v) for v in a])
                c.set_property(k, "quaternion", "quaternion", _yaw_quaternion(yaw))
                c.set_property(k, "scale", "vector3", [length, 1.0, 1.0])
                c.set_property(k, "material.color", "color", list(rgb))
        return cmds

    def static_html(self, play: bool = True) -> str:
        """The animation as one self-contained HTML file (opens offline)."""
        rec = SceneRecorder()
        for cmd in self.commands(play=play):
            rec.send(cmd)
        title = f"loomlab {self.meta.world_name}" if self.meta else "loomlab"
        return rec.static_html(title=title)

    def send_to(self, channel: Any, play: bool = True) -> None:
        """Send the scene and the animation to ``channel`` (a :class:`ZmqChannel`)."""
        channel.send_batch([delete(_ROOT)] + self.commands(play=play), START_TIMEOUT_S)


def _first_frame(anim: Any) -> list[Command]:
    """Static commands that show the animation's frame 0 (seen before "play" is pressed)."""
    cmds = []
    for path, clip in anim.clips.items():
        p = path.lower()
        for name, track in clip.tracks.items():
            if not track.frames or track.frames[0] != 0:
                continue
            value = track.values[0]
            if name == "material.color":
                cmds.append(set_property(p, "color", [*value, 1.0]))
            elif name in ("position", "quaternion", "scale", "visible"):
                cmds.append(set_property(p, name, value))
    return cmds


def _visibility(clip: Any, shown: Sequence[bool]) -> None:
    """Key frames of ``clip``'s ``visible`` track: frame 0 and every frame where ``shown``
    changes."""
    prev = None
    for k, on in enumerate(shown):
        if on != prev:
            clip.set_property(k, "visible", "boolean", on)
            prev = on


class _PathVis:
    """The minimal stand-in for a ``meshcat.Visualizer`` that ``Animation.at_frame`` needs."""

    def __init__(self, path: Any) -> None:
        self.path = path
