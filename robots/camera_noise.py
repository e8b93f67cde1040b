"""Camera noise for sim-to-real: pixel noise, motion blur, brightness jitter, latency.

Everything is off by default and every random draw comes from the generator the caller passes
(a :class:`robots.camera.Camera` seeds its own from :attr:`CameraNoise.seed`). The order applied
to each capture is: motion blur (a mean over sub-frame renders across the exposure, done by the
camera because it needs the renderer), then brightness gain, then Gaussian pixel noise, then
clipping and rounding to uint8, then the latency buffer.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from contract.checks import check_number

T = TypeVar("T")


class CameraNoiseError(ValueError):
    """A camera-noise parameter is invalid; the message names it and the reason."""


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
        seed: seed of the camera's noise generator.
    """

    pixel_std: float = 0.0
    blur_exposure_s: float = 0.0
    blur_samples: int = 5
    brightness_jitter: float = 0.0
    latency_frames: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("pixel_std", "blur_exposure_s", "brightness_jitter"):
            value = check_number(name, getattr(self, name), error=CameraNoiseError, ge=0)
            object.__setattr__(self, name, value)
        for name, low in (("blur_samples", 1), ("latency_frames", 0), ("seed", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise CameraNoiseError(f"{name} must be an integer >= {low}, got {value!r}")

    @property
    def enabled(self) -> bool:
        """True when any noise source is switched on."""
        return (
            self.pixel_std > 0.0
            or (self.blur_exposure_s > 0.0 and self.blur_samples > 1)
            or self.brightness_jitter > 0.0
            or self.latency_frames > 0
        )


def apply_photometric_noise(
    image: NDArray[np.floating], noise: CameraNoise, rng: np.random.Generator
) -> NDArray[np.uint8]:
    """Brightness gain and pixel noise on an image (0-255 scale), returned as uint8.

    Draws from ``rng`` only for the sources that are switched on, so a noise-free camera never
    advances its generator. Works in float32, with the pixel noise drawn as float32 standard
    normals (``rng.standard_normal(shape, dtype=np.float32)``, numpy's ziggurat): the same
    distribution as float64 draws at two thirds of the cost (this runs on every frame), rounded
    to bytes in the end all the same.
    """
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
