"""mp4 (H.264, yuv420p) writing of camera streams, playable in browsers.

Uses imageio with the ffmpeg binary that the ``imageio-ffmpeg`` wheel ships, so nothing is
downloaded at run time.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from contract.files import atomic_path
from trials.sim.stream import FrameSample, TrialMeta, TrialSummary

log = logging.getLogger(__name__)


class Mp4Writer:
    """Write RGB frames of one size to an H.264 mp4 (``yuv420p``, even sizes padded).

    x264's ``veryfast`` preset: its default (``medium``) took 30 ms of CPU per 640×660 overlay
    frame, as much as the whole vision loop, for files 7 % smaller. ``threads``: the encoder's
    threads (``None``: ffmpeg's choice, every core); a live trial's video uses 1, so the
    encoder keeps to one core beside the loop.
    """

    def __init__(self, path: str | Path, fps: float, threads: int | None = None) -> None:
        import imageio.v2 as imageio

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps!r}")
        params = ["-preset", "veryfast"]
        if threads is not None:
            if not (isinstance(threads, int) and threads >= 1):
                raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
            params += ["-threads", str(threads)]
        # written beside the path (contract.files.atomic_path) and moved there by close(), so
        # that an interrupted or failed video never looks complete
        self._file = atomic_path(self.path)
        tmp = self._file.__enter__()
        try:
            self._writer = imageio.get_writer(
                str(tmp), fps=float(fps), codec="libx264", pixelformat="yuv420p",
                macro_block_size=2, ffmpeg_log_level="error", quality=7, ffmpeg_params=params,
            )
        except BaseException as exc:
            self._file.__exit__(type(exc), exc, exc.__traceback__)
            raise
        self.frames = 0
        self._done = False

    def write(self, rgb: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 frame."""
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"frames must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        self._writer.append_data(rgb)
        self.frames += 1

    def close(self) -> None:
        """Finish the file and move it to its path."""
        self._finish(keep=True)

    def abort(self) -> None:
        """Stop the encoder and remove the unfinished file (the path is left as it was)."""
        self._finish(keep=False)

    def _finish(self, keep: bool) -> None:
        """Close the encoder once; move the file to its path (``keep``) or remove it."""
        if self._done:
            return
        self._done = True
        try:
            self._writer.close()
        except BaseException as exc:
            self._file.__exit__(type(exc), exc, exc.__traceback__)  # the file is removed
            if keep or not isinstance(exc, Exception):
                raise
            log.debug("closing the encoder of %s failed", self.path, exc_info=True)
            return
        if keep:
            self._file.__exit__(None, None, None)
        else:
            stop = RuntimeError(f"{self.path}: aborted")
            self._file.__exit__(RuntimeError, stop, None)


class VideoSink:
    """A trial sink writing one vehicle's camera frames (the overlay when present) to mp4."""

    def __init__(self, path: str | Path, vehicle: str = "follower") -> None:
        self.path = Path(path)
        self.vehicle_name = vehicle
        self._writer: Mp4Writer | None = None
        self._fps = 30.0
        self.written = False  # the video is complete at its path

    def start(self, meta: TrialMeta) -> None:
        self._fps = meta.control_hz

    def vehicle(self, sample: object) -> None:
        pass

    def frame(self, sample: FrameSample) -> None:
        if sample.vehicle != self.vehicle_name:
            return
        if self._writer is None:
            self._writer = Mp4Writer(self.path, self._fps, threads=1)
        self._writer.write(sample.overlay if sample.overlay is not None else sample.rgb)

    def switch(self, event: object) -> None:
        pass

    def close(self, summary: TrialSummary | None) -> None:
        """Finish the video; without a summary (the trial failed or was interrupted) discard
        it, so that a video at the path is always a whole trial's."""
        if summary is None:
            self.abort()
            return
        if self._writer is not None:
            self._writer.close()
            self.written = True
            log.info("wrote %s (%d frames)", self.path, self._writer.frames)

    def abort(self) -> None:
        """Discard the video (a sink that was dropped before its end is never closed)."""
        if self._writer is not None:
            self._writer.abort()
