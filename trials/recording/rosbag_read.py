"""Real rover runs from ROS bags: ROS 1 ``.bag`` files and ROS 2 bags (a directory with
``metadata.yaml``, or one ``.mcap`` / ``.db3`` storage file), read with ``rosbags``.

:func:`open_bag` opens a bag; :func:`choose_topic` finds a topic by message type;
:func:`decode_image` and :func:`camera_from_info` decode its messages, and
:class:`OdometryReadings` and :class:`TfReadings` gather odometry message by message (so that a
replay reads the odometry in the same pass as the image stamps).
:func:`trials.recording.rosbag_replay.replay_bag` hands the camera stream, the calibration and
the odometry to the one footage path, and
:func:`trials.recording.rosbag_info.describe_bag` lists a bag's topics (``loomlab info``).

Topics are found by message type (the option that names one instead in brackets):

- the camera stream: ``sensor_msgs/Image`` (raw ``rgb8``, ``bgr8``, ``mono8``, also
  ``rgba8``/``bgra8``, ``8UC1``/``8UC3``/``8UC4``, the Bayer mosaics ``bayer_rggb8``,
  ``bayer_bggr8``, ``bayer_gbrg8``, ``bayer_grbg8``, and YUV 4:2:2 ``yuv422`` (UYVY) and
  ``yuv422_yuy2``) or ``sensor_msgs/CompressedImage`` (JPEG, PNG) (``--image-topic``);
- the calibration: ``sensor_msgs/CameraInfo``, or a camera YAML (``--camera-info-topic``,
  ``--camera``);
- the odometry: ``nav_msgs/Odometry``, else ``tf2_msgs/TFMessage`` on ``/tf``
  (``--odom-topic``).

One candidate is taken; several give a :class:`BagError` that lists them and names the option
that chooses. With several ``CameraInfo`` topics the one beside the image topic (ROS naming:
``/ns/image_raw`` and ``/ns/camera_info``) is taken. Times are the messages' header stamps in
seconds (a message with a zero stamp falls back to the bag's receive time); odometry stamps must
increase. From ``/tf`` the odometry is the transform of ``base_link`` (or ``base_footprint``,
or the only moving child frame), with ``v`` and ``omega`` differenced from it. A bag's camera
mount comes from its static transforms (:mod:`trials.recording.rosbag_mount`), else it is
``forward`` at the default offset, unless a camera YAML (``--camera``) says otherwise.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from robots.camera_model import CameraMount
from trials.recording.footage import ODOMETRY_LIMITS, CameraFile, OdometryTable
from trials.recording.undistort import DISTORTION_COUNTS
from trials.sim.stream import CameraInfo

log = logging.getLogger(__name__)
_DEFAULT = CameraMount()

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"
#: raw encodings read, with their bytes per pixel: colour and grey ones (OpenCV's 8UC1,
#: 8UC3, 8UC4 are grey, BGR and BGRA, as cv_bridge takes them), the four Bayer mosaics of
#: colour cameras that publish their sensor's pixels, and packed YUV 4:2:2 (``yuv422`` is
#: UYVY, ``yuv422_yuy2`` YUYV: what usb_cam publishes)
RAW_ENCODINGS = {"rgb8": 3, "bgr8": 3, "mono8": 1, "rgba8": 4, "bgra8": 4,
                 "8uc1": 1, "8uc3": 3, "8uc4": 4,
                 "bayer_rggb8": 1, "bayer_bggr8": 1, "bayer_gbrg8": 1, "bayer_grbg8": 1,
                 "yuv422": 2, "yuv422_yuy2": 2}
#: OpenCV's conversion to RGB of the encodings that need one (OpenCV names a Bayer pattern by
#: the second row's second and third pixels: ROS's rggb is its BayerBG)
_TO_RGB = {"bayer_rggb8": cv2.COLOR_BayerBG2RGB, "bayer_bggr8": cv2.COLOR_BayerRG2RGB,
           "bayer_gbrg8": cv2.COLOR_BayerGR2RGB, "bayer_grbg8": cv2.COLOR_BayerGB2RGB,
           "yuv422": cv2.COLOR_YUV2RGB_UYVY, "yuv422_yuy2": cv2.COLOR_YUV2RGB_YUY2}
#: base frames looked for on /tf, in this order
BASE_FRAMES = ("base_link", "base_footprint")


class BagError(ValueError):
    """A ROS bag that cannot be used: names the bag, the topic or message, and why."""


# -- opening -----------------------------------------------------------------------------------

def is_ros_bag(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a ROS bag: a ``.bag`` or ``.db3`` file, a directory with
    ``metadata.yaml`` (or one storage file), or an MCAP file with the ``ros2`` profile (a
    loomlab recording has none)."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").exists() or _storage_file(p) is not None
    suffix = p.suffix.lower()
    if suffix in (".bag", ".db3"):
        return p.exists()
    if suffix == ".mcap" and p.is_file():
        return _mcap_profile(p) == "ros2"
    return False


def _mcap_profile(path: Path) -> str | None:
    from mcap.records import Header
    from mcap.stream_reader import StreamReader

    try:
        with open(path, "rb") as fh:
            record = next(iter(StreamReader(fh, skip_magic=False).records), None)
    except Exception:  # noqa: BLE001 - not an MCAP file at all: not a ROS 2 bag either
        return None
    return record.profile if isinstance(record, Header) else None


def _storage_file(directory: Path) -> Path | None:
    files = sorted([*directory.glob("*.mcap"), *directory.glob("*.db3")])
    return files[0] if len(files) == 1 else None


def bag_path(path: str | os.PathLike) -> Path:
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such bag: {p}")
    if p.is_dir() and not (p / "metadata.yaml").exists():
        single = _storage_file(p)
        if single is None:
            raise BagError(f"{p}: a directory without metadata.yaml and not exactly one .mcap "
                           "or .db3 file: not a ROS 2 bag")
        return single
    if p.is_file() and p.suffix.lower() not in (".bag", ".mcap", ".db3"):
        raise BagError(f"{p}: not a ROS bag (expected a .bag file, a ROS 2 bag directory, or "
                       "a .mcap or .db3 file)")
    if p.is_file() and p.suffix.lower() == ".mcap" and _mcap_profile(p) not in ("ros2", None):
        raise BagError(f"{p}: an MCAP file without the ros2 profile (a loomlab recording? use "
                       "'loomlab replay PATH' or 'loomlab info PATH')")
    return p


@contextmanager
def open_bag(path: str | os.PathLike) -> Iterator[Any]:
    """An open ``rosbags.highlevel.AnyReader`` of the bag at ``path``.

    Raises:
        FileNotFoundError: no such path; BagError: not a readable bag (damaged, truncated)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = bag_path(path)
    default = get_typestore(Stores.ROS1_NOETIC if p.suffix.lower() == ".bag"
                            else Stores.ROS2_JAZZY)
    try:
        reader = AnyReader([p], default_typestore=default)
        reader.open()
    except FileNotFoundError as exc:
        raise BagError(f"{path}: not a readable ROS bag ({exc})") from None
    except Exception as exc:  # noqa: BLE001 - rosbags' storages raise many types
        raise BagError(f"{path}: not a readable ROS bag, damaged or truncated "
                       f"({type(exc).__name__}: {exc})") from None
    try:
        yield reader
    finally:
        try:
            reader.close()
        except Exception:  # noqa: BLE001 - closing a damaged bag may fail as well
            log.debug("closing %s failed", path, exc_info=True)


def messages(reader: Any, connections: Sequence[Any], bag: Any) -> Iterator[tuple[Any, int, Any]]:
    """``(connection, receive time ns, message)`` of ``connections`` in bag order; a message
    that cannot be read or decoded raises :class:`BagError`."""
    it = reader.messages(connections=list(connections))
    n = 0
    while True:
        try:
            item = next(it, None)
            if item is None:
                return
            con, ns, raw = item
            msg = reader.deserialize(raw, con.msgtype)
        except Exception as exc:  # noqa: BLE001 - rosbags' storages raise many types
            raise BagError(f"{bag}: message {n} cannot be read, the bag is damaged or "
                           f"truncated ({type(exc).__name__}: {exc})") from None
        n += 1
        yield con, ns, msg


def short_type(msgtype: str) -> str:
    """``sensor_msgs/msg/Image`` -> ``sensor_msgs/Image``."""
    return msgtype.replace("/msg/", "/")


# -- topics --------------------------------------------------------------------------------------

def choose_topic(reader: Any, bag: Any, types: Sequence[str], given: str | None, what: str,
                 option: str, prefer: str | None = None) -> str | None:
    """The topic of ``what`` (one of the message ``types``): ``given`` when set (it must exist
    with such a type), else the only candidate, else ``prefer`` when it is one of them; ``None``
    when there is none. Several candidates and no choice raise :class:`BagError` listing them."""
    counts: dict[str, int] = {}
    kinds: dict[str, str] = {}
    for c in reader.connections:
        counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        kinds[c.topic] = c.msgtype
    candidates = sorted(t for t, k in kinds.items() if k in types)
    listing = ", ".join(f"{t} ({short_type(kinds[t])}, {counts[t]} messages)"
                        for t in candidates) or "none"
    if given is not None:
        if given not in kinds:
            raise BagError(f"{bag}: {option} {given}: no such topic ({what} topics: {listing})")
        if kinds[given] not in types:
            raise BagError(f"{bag}: {option} {given}: is {short_type(kinds[given])}, not "
                           f"{' or '.join(short_type(t) for t in types)}")
        return given
    if len(candidates) == 1:
        return candidates[0]
    if not candidates:
        return None
    if prefer is not None and prefer in candidates:
        return prefer
    raise BagError(f"{bag}: {len(candidates)} {what} topics, choose one with {option}: "
                   f"{listing}")


def sibling_info_topic(image_topic: str) -> str:
    parts = image_topic.rstrip("/").split("/")
    if parts[-1] in ("compressed", "theora", "compressedDepth"):
        parts = parts[:-1]
    return "/".join(parts[:-1] + ["camera_info"])


# -- decoding --------------------------------------------------------------------------------------

def stamp_s(msg: Any, ns: int) -> float:
    """The header stamp of ``msg`` in seconds; the receive time ``ns`` when the stamp is zero."""
    st = msg.header.stamp
    sec = int(st.sec)
    nsec = int(getattr(st, "nanosec", getattr(st, "nsec", 0)))
    if sec == 0 and nsec == 0:
        return ns / 1e9
    return sec + nsec / 1e9


def decode_image(msg: Any, where: str) -> np.ndarray:
    """The RGB ``(H, W, 3)`` or grey ``(H, W)`` uint8 image of a ``sensor_msgs/Image`` (raw
    encodings of :data:`RAW_ENCODINGS`) or ``sensor_msgs/CompressedImage`` (JPEG, PNG).

    Raises:
        BagError: an unknown encoding or data that does not match it (naming ``where``)."""
    if hasattr(msg, "encoding"):
        enc = str(msg.encoding).lower()
        ch = RAW_ENCODINGS.get(enc)
        if ch is None:
            raise BagError(f"{where}: image encoding {msg.encoding!r} is not supported "
                           f"(raw: {', '.join(RAW_ENCODINGS)}; or a JPEG/PNG CompressedImage)")
        h, w, step = int(msg.height), int(msg.width), int(msg.step)
        data = np.asarray(msg.data, dtype=np.uint8)
        if step < w * ch or data.size < h * step:
            raise BagError(f"{where}: {enc} image of {w}x{h} px with step {step} needs "
                           f"{h * step} bytes, has {data.size}")
        rows = data[:h * step].reshape(h, step)[:, :w * ch]
        code = _TO_RGB.get(enc)
        if code is not None:
            if enc.startswith("yuv") and w % 2:
                raise BagError(f"{where}: {enc} image of odd width {w}: YUV 4:2:2 pairs pixels")
            packed = np.ascontiguousarray(rows if ch == 1 else rows.reshape(h, w, ch))
            return cv2.cvtColor(packed, code)
        if ch == 1:
            return np.ascontiguousarray(rows)
        img = rows.reshape(h, w, ch)
        if enc.startswith(("bgr", "8uc")):
            img = img[:, :, 2::-1]
        return np.ascontiguousarray(img[:, :, :3])
    fmt = str(msg.format).lower()
    if fmt and not any(k in fmt for k in ("jpeg", "jpg", "png")):
        raise BagError(f"{where}: compressed image format {msg.format!r} is not supported "
                       "(JPEG or PNG)")
    if "16uc1" in fmt or "32fc1" in fmt:
        raise BagError(f"{where}: compressed image format {msg.format!r} is a depth image, "
                       "not a camera frame")
    buf = np.asarray(msg.data, dtype=np.uint8)
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint8:
        raise BagError(f"{where}: compressed image ({msg.format or 'no format'}, {buf.size} "
                       "bytes) cannot be decoded as an 8-bit JPEG or PNG")
    if img.ndim == 2:
        return img
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def jpeg_bytes(msg: Any) -> bytes | None:
    """The bytes of a ``sensor_msgs/CompressedImage`` that holds a JPEG stream (they begin
    with the JPEG start-of-image marker, whatever its ``format`` says); None for a raw image
    or a PNG."""
    if hasattr(msg, "encoding"):
        return None
    data = bytes(np.asarray(msg.data, dtype=np.uint8))
    return data if data[:2] == b"\xff\xd8" else None


def yaw_of(q: Any) -> float:
    """The yaw (rotation about z) of a quaternion message."""
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


#: the mount of a bag camera that ``/tf_static`` does not place, (kind, offset_m, yaw_deg,
#: pitch_deg, roll_deg): robots.camera_model.CameraMount's default (forward, level, 0.20 m
#: ahead and 0.15 m up)
DEFAULT_MOUNT = (_DEFAULT.kind, _DEFAULT.offset_m, _DEFAULT.yaw_deg, _DEFAULT.pitch_deg,
                 _DEFAULT.roll_deg)


def is_rectified_topic(topic: str) -> bool:
    """Whether an image topic carries rectified images by ROS naming (``image_proc``:
    ``image_rect``, ``image_rect_color``, also under ``/compressed``)."""
    return any(part.startswith("image_rect") for part in topic.split("/"))


def camera_from_info(msg: Any, where: str, rate_hz: float,
                     mount: tuple[str, tuple[float, float, float], float, float, float]
                     = DEFAULT_MOUNT,
                     rectified: bool = False) -> CameraFile:
    """A :class:`CameraFile` from a ``sensor_msgs/CameraInfo`` message (ROS 1 or 2 field
    names) with ``mount`` = (kind, offset_m, yaw_deg, pitch_deg, roll_deg) (default
    :data:`DEFAULT_MOUNT`; :mod:`trials.recording.rosbag_mount` reads it from ``/tf_static``).
    For ``rectified`` images (already undistorted, :func:`is_rectified_topic`) the camera is
    the projection matrix ``P``'s, without distortion, as ``sensor_msgs/CameraInfo`` defines
    it; ``K`` when ``P`` is not set (all zero). A region of interest and binning give the
    published images' size and focal lengths (:func:`_reduced`).

    Raises:
        BagError: a zero size or focal length, a distortion model other than those of
        :data:`trials.recording.undistort.DISTORTION_COUNTS`, or a wrong number of
        coefficients for it."""
    k = [float(v) for v in (msg.k if hasattr(msg, "k") else msg.K)]
    d = [float(v) for v in (msg.d if hasattr(msg, "d") else msg.D)]
    w, h = int(msg.width), int(msg.height)
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise BagError(f"{where}: image size {w}x{h} is out of range 16..8192")
    if rectified:
        p = [float(v) for v in (msg.p if hasattr(msg, "p") else msg.P)]
        if len(p) != 12 or not all(math.isfinite(v) for v in p):
            raise BagError(f"{where}: P must be 12 finite numbers, got {p}")
        if p[0] > 0 and p[5] > 0:
            k, d = [p[0], 0.0, p[2], 0.0, p[5], p[6], 0.0, 0.0, 1.0], []
        else:
            log.warning("%s: P is not set for rectified images; taking K without distortion",
                        where)
            d = []
    if len(k) != 9 or not all(math.isfinite(v) for v in k) or not (k[0] > 0 and k[4] > 0):
        raise BagError(f"{where}: K must be 9 finite numbers with fx, fy > 0, got {k}")
    if not (0 <= k[2] <= w and 0 <= k[5] <= h):
        raise BagError(f"{where}: the principal point ({k[2]:g}, {k[5]:g}) is outside the "
                       f"{w}x{h} image")
    if not all(math.isfinite(v) for v in d):
        raise BagError(f"{where}: D must be finite numbers, got {d}")
    model = str(msg.distortion_model or "") if d else ""
    if any(abs(v) > 0 for v in d):
        if model not in DISTORTION_COUNTS:
            raise BagError(f"{where}: distortion_model {model!r} is not supported "
                           f"({', '.join(DISTORTION_COUNTS)})")
        if len(d) not in DISTORTION_COUNTS[model]:
            raise BagError(f"{where}: {model} takes "
                           f"{' or '.join(map(str, DISTORTION_COUNTS[model]))} distortion "
                           f"coefficients, got {len(d)}")
    (w, h), (fx, fy, cx, cy) = _reduced(msg, w, h, (k[0], k[4], k[2], k[5]), where)
    kind, offset, yaw, pitch, roll = mount
    info = CameraInfo(w, h, fx, fy, cx, cy, kind, float(rate_hz),  # type: ignore[arg-type]
                      tuple(offset), yaw, pitch, roll)
    return CameraFile(info, str(msg.header.frame_id or "camera"), model, tuple(d))


def _reduced(msg: Any, w: int, h: int, focal: tuple[float, float, float, float], where: str
             ) -> tuple[tuple[int, int], tuple[float, float, float, float]]:
    """The image size and (fx, fy, cx, cy) of the images a camera publishes when its
    ``CameraInfo`` sets a region of interest and binning (REP 104; calibration at full
    resolution ``w`` x ``h``): the ROI cut first, then the binning, as ROS's image_geometry
    does (``cx = (cx_full - x_offset) / binning_x``, size ``roi.width / binning_x``). A zero
    ROI is the whole image, a binning of 0 is 1."""
    bx, by = int(getattr(msg, "binning_x", 0) or 1), int(getattr(msg, "binning_y", 0) or 1)
    roi = getattr(msg, "roi", None)
    x0, y0, rw, rh = ((int(roi.x_offset), int(roi.y_offset), int(roi.width), int(roi.height))
                      if roi is not None else (0, 0, 0, 0))
    if (x0, y0, rw, rh) == (0, 0, 0, 0):
        rw, rh = w, h
    if not (1 <= bx <= 16 and 1 <= by <= 16):
        raise BagError(f"{where}: binning {bx}x{by} is out of range 1..16")
    if rw < 1 or rh < 1 or x0 + rw > w or y0 + rh > h:
        raise BagError(f"{where}: region of interest {rw}x{rh} at ({x0}, {y0}) is not inside "
                       f"the {w}x{h} calibration")
    if (bx, by, x0, y0, rw, rh) == (1, 1, 0, 0, w, h):
        return (w, h), focal
    fx, fy, cx, cy = focal
    size = (rw // bx, rh // by)
    if not (16 <= size[0] and 16 <= size[1]):
        raise BagError(f"{where}: the published images would be {size[0]}x{size[1]} px "
                       "(region of interest and binning), under 16")
    return size, (fx / bx, fy / by, (cx - x0) / bx, (cy - y0) / by)


def _odometry_table(times: list[float], v: list[float], w: list[float], x: list[float],
                    y: list[float], th: list[float], where: str) -> OdometryTable:
    """The readings as a table. A stamp before the one before it is refused; a reading that
    repeats the stamp before it (a driver or a tf broadcaster publishing twice) is left out,
    with a warning, keeping the first. A reading with a value that is not finite is refused,
    naming it."""
    for name, key, col in (("stamp", "t", times), ("twist linear.x (v)", "v", v),
                           ("twist angular.z (omega)", "omega", w), ("position.x", "x", x),
                           ("position.y", "y", y), ("yaw", "theta", th)):
        a = np.asarray(col, float)
        bad = np.nonzero(~np.isfinite(a))[0]
        if bad.size:
            raise BagError(f"{where}: message {int(bad[0])}: {name} is {col[int(bad[0])]}, not "
                           "a finite number")
        limit = ODOMETRY_LIMITS[key]  # an odometry CSV's bounds
        far = np.nonzero(np.abs(a) > limit)[0]
        if far.size:
            raise BagError(f"{where}: message {int(far[0])}: {name} is {col[int(far[0])]:g}, "
                           f"beyond ±{limit:g}")
    t = np.asarray(times, float)
    d = np.diff(t)
    back = np.nonzero(d < 0)[0]
    if back.size:
        i = int(back[0]) + 1
        raise BagError(f"{where}: header stamps must increase: message {i} is at "
                       f"{t[i]:.9f} s after {t[i - 1]:.9f} s")
    keep = np.concatenate([[True], d > 0]) if t.size else np.zeros(0, bool)
    if not keep.all():
        log.warning("%s: %d odometry readings repeat the stamp before them; left out", where,
                    int((~keep).sum()))
    if int(keep.sum()) < 2:
        raise BagError(f"{where}: need at least 2 odometry readings at distinct stamps, got "
                       f"{int(keep.sum())}")
    cols = [np.asarray(c, float)[keep] for c in (v, w, x, y, th)]
    return OdometryTable(t[keep], cols[0], cols[1], cols[2], cols[3], np.unwrap(cols[4]), True)


class OdometryReadings:
    """``nav_msgs/Odometry`` readings (pose x, y, yaw; twist linear x, angular z) at their
    header stamps, gathered message by message (:meth:`add`) in one pass over a bag."""

    def __init__(self) -> None:
        self._cols: tuple[list[float], ...] = ([], [], [], [], [], [])
        self.child_frame = ""  # the first message's child_frame_id: the frame it moves

    def add(self, msg: Any, ns: int) -> None:
        p, tw = msg.pose.pose, msg.twist.twist
        if not self._cols[0]:
            self.child_frame = str(msg.child_frame_id or "").lstrip("/")
        for col, val in zip(self._cols, (stamp_s(msg, ns), tw.linear.x, tw.angular.z,
                                         p.position.x, p.position.y, yaw_of(p.orientation)),
                            strict=True):
            col.append(float(val))

    def table(self, where: str) -> OdometryTable:
        """The readings as a table (stamps must increase; ``where`` names the topic in
        errors)."""
        return _odometry_table(*self._cols, where=where)


class TfReadings:
    """Odometry from the transforms on ``/tf`` (``tf2_msgs/TFMessage``), gathered message by
    message (:meth:`add`): the base frame's pose from its transform, ``v`` and ``omega`` from
    differences."""

    def __init__(self) -> None:
        self._series: dict[str, list[tuple[float, float, float, float]]] = {}

    def add(self, msg: Any, ns: int) -> None:
        for tf in msg.transforms:
            tr = tf.transform
            self._series.setdefault(str(tf.child_frame_id).lstrip("/"), []).append(
                (stamp_s(tf, ns), float(tr.translation.x), float(tr.translation.y),
                 yaw_of(tr.rotation)))

    def table(self, where: str) -> tuple[OdometryTable, str]:
        """The base frame's odometry (``base_link``, ``base_footprint`` or the only moving
        child frame) and that frame (``where`` names the topic in errors)."""
        moving = sorted(f for f, s in self._series.items() if len(s) >= 2)
        named = [f for b in BASE_FRAMES for f in moving if f == b or f.endswith("/" + b)]
        if named:
            frame = named[0]
        elif len(moving) == 1:
            frame = moving[0]
        else:
            raise BagError(f"{where}: no base_link or base_footprint transform and "
                           f"{len(moving)} moving frames ({', '.join(moving) or 'none'}); "
                           "give --odom-topic with a nav_msgs/Odometry topic")
        rows = self._series.get(frame, [])
        t = [r[0] for r in rows]
        x, y = np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
        th = np.unwrap(np.array([r[3] for r in rows]))
        table = _odometry_table(t, [0.0] * len(t), [0.0] * len(t), list(x), list(y), list(th),
                                where=f"{where} ({frame})")
        x, y, th = table.x, table.y, table.theta
        dt = np.diff(table.t)
        c, s = np.cos(th[:-1]), np.sin(th[:-1])
        v = (np.diff(x) * c + np.diff(y) * s) / dt
        w = np.diff(th) / dt
        table = OdometryTable(table.t, np.append(v, v[-1]), np.append(w, w[-1]), table.x,
                              table.y, table.theta, True)
        return table, frame
