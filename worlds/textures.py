"""Procedural textures for world scenes, generated with numpy from a fixed seed.

Every texture is a ``(size, size, 3)`` ``uint8`` RGB array that tiles seamlessly (the noise is
periodic), so a mesh may repeat it with UV coordinates larger than 1. The patterns are chosen
to give FAST/FREAK corners: blotches and streaks with strong luminance contrast at a scale of a
few texels, so a landmark seen from a few metres carries dozens of keypoints.

Contract: the same ``(kind, seed, size, colour)`` always gives the same array, on any machine.
``write_png`` writes a texture to disk for ``pybullet.loadTexture``.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np

#: Texture kinds this module can generate.
TEXTURE_KINDS = ("bark", "pole", "vine", "foliage", "ground", "noise", "binary")
#: Squares per side of the ``binary`` texture (each 4 texels at the default size 256).
BINARY_CELLS = 64

# Default base colours (RGB in 0..1) per kind; a landmark's visual options may override them.
DEFAULT_COLOURS: dict[str, tuple[float, float, float]] = {
    "bark": (0.42, 0.30, 0.20),
    "pole": (0.55, 0.50, 0.42),
    "vine": (0.36, 0.30, 0.18),
    "foliage": (0.22, 0.42, 0.16),
    "ground": (0.45, 0.42, 0.30),
    "noise": (0.50, 0.50, 0.50),
    "binary": (0.60, 0.60, 0.60),
}


def periodic_noise(
    rng: np.random.Generator, size: int, cells: int, *, aspect: tuple[int, int] = (1, 1)
) -> np.ndarray:
    """Smooth, seamlessly tiling value noise in [0, 1] of shape ``(size, size)``.

    ``cells`` random values per side (times ``aspect`` = (rows, cols) multipliers) are
    interpolated bicubically on a wrapped grid, so the result tiles without seams.
    """
    import cv2  # imported here so that importing the schema does not load OpenCV

    rows, cols = cells * aspect[0], cells * aspect[1]
    grid = rng.random((rows, cols))
    # Pad by wrapping so interpolation across the border uses the opposite side.
    pad = 2
    wrapped = np.pad(grid, pad, mode="wrap")
    scale_y, scale_x = size / rows, size / cols
    big = cv2.resize(
        wrapped,
        (round(wrapped.shape[1] * scale_x), round(wrapped.shape[0] * scale_y)),
        interpolation=cv2.INTER_CUBIC,
    )
    oy, ox = round(pad * scale_y), round(pad * scale_x)
    out = big[oy : oy + size, ox : ox + size]
    lo, hi = float(out.min()), float(out.max())
    return (out - lo) / max(hi - lo, 1e-9)


def fractal_noise(
    rng: np.random.Generator,
    size: int,
    base_cells: int,
    octaves: int = 4,
    *,
    aspect: tuple[int, int] = (1, 1),
) -> np.ndarray:
    """Sum of ``octaves`` periodic noises, each twice as fine and half as strong, in [0, 1]."""
    total = np.zeros((size, size))
    weight, norm = 1.0, 0.0
    for octave in range(octaves):
        cells = base_cells * 2**octave
        if cells > size // 2:
            break
        total += weight * periodic_noise(rng, size, cells, aspect=aspect)
        norm += weight
        weight *= 0.5
    total /= norm
    lo, hi = float(total.min()), float(total.max())
    return (total - lo) / max(hi - lo, 1e-9)


def _colourize(
    lum: np.ndarray, colour: tuple[float, float, float], lo: float = 0.25, hi: float = 1.6
) -> np.ndarray:
    """Map luminance in [0, 1] to RGB around ``colour`` (dark ``lo``x to bright ``hi``x)."""
    gain = lo + (hi - lo) * lum
    rgb = np.clip(gain[..., None] * np.asarray(colour)[None, None, :], 0.0, 1.0)
    return (rgb * 255.0 + 0.5).astype(np.uint8)


def _blotches(rng: np.random.Generator, size: int, cells: int, levels: int = 4) -> np.ndarray:
    """Quantized fractal noise: flat patches with sharp borders (corners for FAST)."""
    n = fractal_noise(rng, size, cells, octaves=3)
    # Histogram-equalize so every level covers a similar area, then quantize.
    ranks = np.argsort(np.argsort(n.ravel())).reshape(n.shape) / (n.size - 1)
    return np.floor(ranks * levels).clip(0, levels - 1) / (levels - 1)


def make_texture(
    kind: str,
    seed: int,
    size: int = 256,
    colour: tuple[float, float, float] | None = None,
) -> np.ndarray:
    """A seamlessly tiling RGB texture of the given kind (see ``TEXTURE_KINDS``).

    Args:
        kind: one of ``TEXTURE_KINDS``.
        seed: seed of ``numpy.random.default_rng``; the same seed gives the same texture.
        size: side in texels (a power of two, 32..2048).
        colour: base RGB in [0, 1]; ``None`` uses ``DEFAULT_COLOURS[kind]``.

    Raises:
        ValueError: unknown kind, bad size or colour.
    """
    if kind not in TEXTURE_KINDS:
        raise ValueError(f"texture kind {kind!r} is not one of {TEXTURE_KINDS}")
    if size < 32 or size > 2048 or size & (size - 1):
        raise ValueError(f"texture size must be a power of two in [32, 2048], got {size}")
    base = DEFAULT_COLOURS[kind] if colour is None else tuple(float(c) for c in colour)
    if len(base) != 3 or not all(0.0 <= c <= 1.0 for c in base):
        raise ValueError(f"texture colour must be 3 values in [0, 1], got {colour!r}")
    rng = np.random.default_rng(seed)
    if kind == "bark":
        # Vertical furrows (noise stretched along v) crossed by blotchy plates.
        furrows = fractal_noise(rng, size, 8, octaves=3, aspect=(1, 3))
        plates = _blotches(rng, size, 6, levels=4)
        lum = 0.55 * (furrows > 0.5) + 0.45 * plates
    elif kind == "vine":
        # Fine bands across the strand plus blotches: corners all along a thin strand.
        bands = periodic_noise(rng, size, 24, aspect=(1, 1))
        plates = _blotches(rng, size, 10, levels=3)
        lum = 0.5 * (bands > 0.5) + 0.5 * plates
    elif kind == "pole":
        # Weathered paint: large high-contrast patches with darker speckle.
        patches = _blotches(rng, size, 8, levels=4)
        speckle = fractal_noise(rng, size, 32, octaves=2) > 0.72
        lum = 0.85 * patches + 0.15 - 0.5 * speckle
    elif kind == "foliage":
        leaves = _blotches(rng, size, 12, levels=5)
        gaps = fractal_noise(rng, size, 16, octaves=2) > 0.78
        lum = np.where(gaps, 0.0, leaves)
    elif kind == "ground":
        # Mottled soil and grass with pebbles (bright dots) and dark tufts.
        mottle = _blotches(rng, size, 8, levels=4)
        fine = fractal_noise(rng, size, 32, octaves=2)
        lum = 0.6 * mottle + 0.25 * (fine > 0.6) + 0.15
        lum = np.where(fine < 0.18, 0.05, lum)
    elif kind == "binary":
        # Random black-and-white squares, as on the walls of Gazebo test corridors.
        cells = min(BINARY_CELLS, size)
        bits = rng.integers(0, 2, (cells, cells)).astype(float)
        lum = np.kron(bits, np.ones((size // cells, size // cells)))
    else:  # noise
        lum = _blotches(rng, size, 16, levels=2)
    return _colourize(np.clip(lum, 0.0, 1.0), base)


def write_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an RGB ``uint8`` image as PNG (atomically: a temporary file, then a rename)."""
    import cv2

    path = Path(path)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 RGB image, got {image.shape} {image.dtype}")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex}.tmp.png")
    if not cv2.imwrite(str(tmp), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {tmp}")
    tmp.replace(path)
    return path
