"""MeshCat viewing of trials: live in a browser while a trial runs, or as an animation.

Live: :class:`MeshcatViewer` is a :class:`~trials.sim.stream.TrialSink`. At ``start`` it starts a
MeshCat server (or connects to one given by ``zmq_url``) and draws the world, the rovers with
their camera frustums and labels; during the trial it streams the rover poses, their trails,
the rays to the landmarks in use (coloured by loom) and the active primitive, at most
``rate_hz`` times per wall-clock second (default 30), so viewing costs the trial a bounded share
of its time whatever its speed.

Playback: :class:`AnimationBuilder` is a sink that keeps the stream and turns it into a MeshCat
animation (time slider, play / pause / reset in the viewer's "Animations" panel); its
:meth:`~AnimationBuilder.static_html` is one self-contained HTML file (the MeshCat JavaScript
bundle and every scene command inlined; no network access needed to open it).

What is drawn (paths under ``/meshcat``):

- ``world/ground``, ``world/landmarks/<id>/{solid,foliage}``, ``world/scenery/...``: the same
  procedural meshes as the PyBullet scene (:func:`worlds.scene.landmark_meshes`), in flat
  colours: the landmark's ``visual.colour`` (or the default colour of its texture kind);
- ``world/obstacles/<id>``: each solid obstacle (wall, box, cylinder, sphere, mesh) as the
  scene's mesh (:func:`worlds.solid_scene.solid_mesh`) in its texture's flat colour (grey for
  an image texture);
- ``rovers/<name>``: chassis and wheels from :class:`robots.urdf.RoverSpec` (a leader -- a
  vehicle whose name starts with ``"leader"`` -- in the leader's orange with its marker panel,
  others in the follower's slate blue), the camera frustum of each camera of the vehicle
  (``TrialMeta.cameras[name]``, drawn ``frustum_m`` deep) and a label with the active primitive;
- ``trails/<name>``: the path driven so far (a light tint of the rover's colour);
- ``rays/<name>``: a ray from the camera position to each landmark of the active primitive
  (``u_d[b,c]`` -> ``b`` and ``c``; ``u_f[leader]`` -> the leader rover), coloured by its loom
  (:func:`loom_colour`): the perceived loom of the latest frame's percept, else the loom of the
  ground truth computed from the pose.

Safety: the MeshCat server listens on 127.0.0.1 unless a host is given; its ZeroMQ command port
always listens on 127.0.0.1. Every request to the server has a timeout; a viewer that cannot
start, whose server dies or that fails in any other way logs ONE warning and switches itself off
-- the trial goes on (the same contract as :class:`~trials.sim.stream.GuardedSink`).

The server is MeshCat's own (``meshcat.servers.zmqserver``) started as a subprocess
(``python -m trials.viewer --host HOST``) with its web port bound to ``HOST`` (MeshCat itself
binds all interfaces) and a watchdog that ends it when its parent process is gone.

Modules (everything public is re-exported here: ``from trials.viewer import X``):

- :mod:`~trials.viewer.errors`: :class:`ViewerError`, :class:`ViewerDisconnected`;
- :mod:`~trials.viewer.commands`: MeshCat commands (``set_object``, ``set_transform``, ...);
- :mod:`~trials.viewer.elements`: meshes, lines, labels, rays and their transforms;
- :mod:`~trials.viewer.scene`: what is drawn (world, rovers, frustums, rays, browser camera);
- :mod:`~trials.viewer.channel`: :class:`ZmqChannel`, the client of a server's ZeroMQ port;
- :mod:`~trials.viewer.recorder`: :class:`SceneRecorder` and :func:`static_html` (no server);
- :mod:`~trials.viewer.server`: the MeshCat server subprocess (:func:`start_server`);
- :mod:`~trials.viewer.live`: :class:`MeshcatViewer`, the live sink;
- :mod:`~trials.viewer.playback`: :class:`AnimationBuilder`, the animation and HTML export;
- :mod:`~trials.viewer.synthetic`: :func:`synthetic_stream` and :func:`replay` (no simulator).
"""

from __future__ import annotations

from trials.viewer.channel import BATCH_COMMAND, DEFAULT_TIMEOUT_S, START_TIMEOUT_S, ZmqChannel
from trials.viewer.commands import Command, delete, set_object, set_property, set_transform
from trials.viewer.errors import ViewerDisconnected, ViewerError
from trials.viewer.live import DEFAULT_RATE_HZ, MAX_RATE_HZ, TRAIL_PERIOD_S, MeshcatViewer
from trials.viewer.playback import ANIMATION_FPS, TRAIL_PIECE_S, AnimationBuilder
from trials.viewer.recorder import SceneRecorder, static_html
from trials.viewer.scene import (
    FRUSTUM_RGB,
    INVALID_RAY_RGB,
    LOOM_COLOUR_MAX,
    ViewOptions,
    camera_commands,
    camera_rotation,
    cameras_of,
    default_camera,
    frustum_points,
    is_leader,
    loom_colour,
    ray_segments,
    rover_commands,
    rover_rgb,
    targets_of,
    world_commands,
)
from trials.viewer.server import (
    DEFAULT_HOST,
    MeshcatServer,
    serve,
    start_server,
    validate_host,
    validate_zmq_url,
)
from trials.viewer.synthetic import replay, synthetic_stream

__all__ = [
    "ANIMATION_FPS", "BATCH_COMMAND", "DEFAULT_HOST", "DEFAULT_RATE_HZ", "DEFAULT_TIMEOUT_S",
    "FRUSTUM_RGB", "INVALID_RAY_RGB", "LOOM_COLOUR_MAX", "MAX_RATE_HZ", "START_TIMEOUT_S",
    "TRAIL_PERIOD_S", "TRAIL_PIECE_S",
    "AnimationBuilder", "Command", "MeshcatServer", "MeshcatViewer", "SceneRecorder",
    "ViewOptions", "ViewerDisconnected", "ViewerError", "ZmqChannel",
    "camera_commands", "camera_rotation", "cameras_of", "default_camera", "delete",
    "frustum_points", "is_leader", "loom_colour", "ray_segments", "replay", "rover_commands",
    "rover_rgb", "serve", "set_object", "set_property", "set_transform", "start_server",
    "static_html", "synthetic_stream", "targets_of", "validate_host", "validate_zmq_url",
    "world_commands",
]
