"""Camera noise for sim-to-real: pixel noise, motion blur, brightness jitter, JPEG, latency.

Everything is off by default and every random draw comes from the generator the caller passes
(a :class:`robots.camera.Camera` seeds its own from :attr:`CameraNoise.seed`). The order applied
to each capture is: motion blur (a mean over sub-frame renders across the exposure, done by the
camera because it needs the renderer), then brightness gain, then Gaussian pixel noise, then
clipping and rounding to uint8, then the camera's own JPEG compression (a USB camera streaming
MJPEG: the frame is what the host decodes from the camera's bytes, :func:`jpeg_stage`), then
the latency buffer.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

from contract.checks import check_number

T = TypeVar("T")


class CameraNoiseError(ValueError):
    """A camera-noise parameter is invalid; the message names it and the reason."""


#: the most sub-frame renders a blurred frame may average (each is a full render)
MAX_BLUR_SAMPLES = 64
#: the longest camera latency (frames)
MAX_LATENCY_FRAMES = 1000

@dataclass(frozen=True)
class CameraNoise:
    """Image noise settings (all off by default).

    Attributes:
        pixel_std: standard deviation of additive Gaussian noise per pixel and channel, in
            intensity units (0-255 scale).
        blur_exposure_s: exposure time in s over which the image is averaged (motion blur);
            0 disables blur.
        blur_samples: number of sub-frame renders averaged across the exposure (>= 2 for blur).
        brightness_jitter: standard deviation of a per-frame multiplicative gain around 1.
        latency_frames: frames of delay N: each capture returns the frame captured N captures ago.
        jpeg_quality: 0 (the default) for a camera that delivers its pixels as they are; 1..100
            for one that streams JPEG at that quality (MJPEG, as most USB cameras do): each
            frame is the image decoded from the camera's bytes, which the frame keeps
            (:attr:`robots.camera.Frame.jpeg`). No random draw.
        seed: seed of the camera's noise generator.
    """

    pixel_std: float = 0.0
    blur_exposure_s: float = 0.0
    blur_samples: int = 5
    brightness_jitter: float = 0.0
    latency_frames: int = 0
    jpeg_quality: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        # upper bounds where a value costs time: a second's exposure, a few dozen renders per
        # frame, a thousand frames of delay (beyond, a value is a typo, not a camera)
        for name, high in (("pixel_std", None), ("blur_exposure_s", 1.0),
                           ("brightness_jitter", None)):
            value = check_number(name, getattr(self, name), error=CameraNoiseError, ge=0,
                                 le=high)
            object.__setattr__(self, name, value)
        for name, low, high in (("blur_samples", 1, MAX_BLUR_SAMPLES),
                                ("latency_frames", 0, MAX_LATENCY_FRAMES),
                                ("jpeg_quality", 0, 100), ("seed", 0, None)):
            value = getattr(self, name)
            if (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low
                    or (high is not None and value > high)):
                raise CameraNoiseError(f"{name} must be an integer >= {low}"
                                       + ("" if high is None else f" and <= {high}")
                                       + f", got {value!r}")

    @property
    def enabled(self) -> bool:
        """True when any noise source is switched on."""
        return (
            self.pixel_std > 0.0
            or (self.blur_exposure_s > 0.0 and self.blur_samples > 1)
            or self.brightness_jitter > 0.0
            or self.latency_frames > 0
            or self.jpeg_quality > 0
        )


def apply_photometric_noise(
    image: NDArray[np.floating] | NDArray[np.uint8], noise: CameraNoise, rng: np.random.Generator
) -> NDArray[np.uint8]:
    """Brightness gain and pixel noise on an image (0-255 scale), returned as uint8.

    Draws from ``rng`` only for the sources that are switched on, so a noise-free camera never
    advances its generator. The result is ``clip(rint(gain * image + pixel_std * z), 0, 255)``
    with ``z`` standard normal per pixel and channel. For a uint8 image without brightness
    jitter (a trial's camera, every frame) that is ``clip(image + n, 0, 255)`` with ``n`` the
    rounded normal ``rint(pixel_std * z)``, which :func:`rounded_normal` draws as integers
    directly: the same distribution, in about a quarter of the time. Otherwise (jitter, or the
    float mean of a motion blur) it works in float32 with float32 standard normals
    (``rng.standard_normal(shape, dtype=np.float32)``, numpy's ziggurat).
    """
    if (noise.brightness_jitter == 0.0 and noise.pixel_std > 0.0
            and np.asarray(image).dtype == np.uint8
            and noise.pixel_std <= _MAX_INTEGER_STD):
        img16 = np.asarray(image).astype(np.int16)
        img16 += rounded_normal(img16.shape, noise.pixel_std, rng)
        np.clip(img16, 0, 255, out=img16)
        return img16.astype(np.uint8)
    img = np.asarray(image, dtype=np.float32)
    if img is image:
        img = img.copy()  # never change the caller's array
    if noise.brightness_jitter > 0.0:
        gain = max(0.0, 1.0 + noise.brightness_jitter * float(rng.standard_normal()))
        img *= np.float32(gain)
    if noise.pixel_std > 0.0:
        out = rng.standard_normal(img.shape, dtype=np.float32)
        out *= np.float32(noise.pixel_std)
        out += img
        img = out
    np.rint(img, out=img)
    np.clip(img, 0, 255, out=img)
    return img.astype(np.uint8)


def jpeg_stage(rgb: NDArray[np.uint8], quality: int) -> tuple[NDArray[np.uint8], bytes]:
    """A camera's own JPEG compression of an ``(H, W, 3)`` uint8 RGB image: its bytes (OpenCV's
    encoder at ``quality`` 1..100, colour as ``sensor_msgs/CompressedImage``'s ``bgr8``) and
    the RGB image decoded from them as a reader decodes them (OpenCV, BGR to RGB), so a
    recording or a bag that keeps the bytes gives a replay the very pixels the camera gave."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - OpenCV encodes every uint8 RGB image
        raise CameraNoiseError(f"OpenCV could not JPEG-encode a {rgb.shape} frame")
    data = buf.tobytes()
    decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    return cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB), data


#: Beyond this pixel_std the rounded normals are drawn in float (their table would be large).
_MAX_INTEGER_STD = 1000.0
_SPLIT = np.int16(np.iinfo(np.int16).min)  # table entry of a 16-bit cell that holds a bin edge


@functools.lru_cache(maxsize=8)
def _rounded_normal_table(std: float) -> tuple[NDArray[np.int16], NDArray[np.uint64], int]:
    """The inverse CDF of ``rint(std * z)`` on 32-bit uniforms ``u``, in two levels.

    ``edges[i] = round(2^32 * Phi((k_i + 1/2) / std))`` for ``k_i = -K .. K - 1``: the value of
    ``u`` is ``-K`` plus the number of edges at or below ``u``, so ``P(k) = Phi((k + 1/2) /
    std) - Phi((k - 1/2) / std)`` to within ``2^-32`` (``K`` is where the tails beyond
    ``+-K`` hold less than that: they go to ``+-K``). ``table[u >> 16]`` is that value when
    the 16-bit cell holds no edge, else ``_SPLIT``.
    """
    k_max = int(math.ceil(6.5 * std + 0.5))
    ks = np.arange(-k_max, k_max, dtype=np.float64)
    edges = np.rint(ndtr((ks + 0.5) / std) * 2.0**32).astype(np.uint64)
    first = np.arange(1 << 16, dtype=np.uint64) << np.uint64(16)
    lo = np.searchsorted(edges, first, side="right")
    hi = np.searchsorted(edges, first + np.uint64(0xFFFF), side="right")
    table = np.where(lo == hi, lo - k_max, _SPLIT).astype(np.int16)
    table.flags.writeable = False
    return table, edges, k_max


def rounded_normal(shape: tuple[int, ...], std: float, rng: np.random.Generator
                   ) -> NDArray[np.int16]:
    """Integers distributed as ``rint(std * z)``, ``z`` standard normal, one per element.

    Each is the inverse CDF of a 32-bit uniform (see :func:`_rounded_normal_table`): 16 random
    bits per element, looked up in a table of 65536 entries, and 16 more for the few elements
    (about ``14 std`` in 65536) whose first 16 bits fall on a bin edge. Two draws from ``rng``
    per call, so the result is repeatable per seed. ``0 < std <= 1000``.
    """
    if not 0.0 < std <= _MAX_INTEGER_STD:
        raise CameraNoiseError(f"pixel_std must be in (0, {_MAX_INTEGER_STD:g}] for integer "
                               f"noise, got {std!r}")
    table, edges, k_max = _rounded_normal_table(float(std))
    top = rng.integers(0, 1 << 16, size=shape, dtype=np.uint16)
    out = np.take(table, top, mode="clip")  # uint16 indices are in range: no bounds checks
    flat = out.reshape(-1)
    split = np.flatnonzero(flat == _SPLIT)
    if split.size:
        low = rng.integers(0, 1 << 16, size=split.size, dtype=np.uint16)
        u = (top.reshape(-1)[split].astype(np.uint64) << np.uint64(16)) | low
        flat[split] = np.searchsorted(edges, u, side="right") - k_max
    return out


class LatencyBuffer(Generic[T]):
    """A delay line of N items: :meth:`push` returns the item pushed N pushes ago.

    While fewer than N earlier items exist it returns the oldest one held, so the first
    captures repeat frame 0 instead of returning nothing.
    """

    def __init__(self, frames: int) -> None:
        if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 0:
            raise CameraNoiseError(f"latency frames must be an integer >= 0, got {frames!r}")
        self.frames = int(frames)
        self._queue: deque[T] = deque(maxlen=self.frames + 1)

    def push(self, item: T) -> T:
        """Store ``item`` and return the delayed item."""
        self._queue.append(item)
        return self._queue[0]
