"""Exceptions of the vision package. All are ``ValueError`` subclasses whose message names the
bad parameter, field or file and the reason."""

from __future__ import annotations


class VisionError(ValueError):
    """Base class of the vision package's errors."""


class VisionConfigError(VisionError):
    """A configuration value (intrinsics, mount, estimator or tracker setting) is invalid."""


class VisionInputError(VisionError):
    """An input at run time (a frame, an odometry reading, a file) is invalid."""
