"""Lucas-Kanade tracking of the live tracks with a forward-backward check (step 1 of
:meth:`vision.tracks.Tracker.update`).

``cv2.calcOpticalFlowPyrLK`` tracks each point on its own (the pyramids depend on the images
alone), so the backward pass runs only for the points whose forward pass converged inside
the image: the others fail either way, and the points kept get the results a backward pass
over all of them gives.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def forward_backward(cv2: Any, prev: NDArray[np.uint8], gray: NDArray[np.uint8],
                     p0: NDArray[np.float32], lk: dict, fb_max_px: float
                     ) -> tuple[NDArray[np.float32], NDArray[np.bool_], NDArray[np.bool_]]:
    """Track the points ``p0`` ``(N, 2)`` (float32) from ``prev`` into ``gray`` and back
    (``lk``: the ``calcOpticalFlowPyrLK`` settings). Returns the positions ``p1`` ``(N, 2)``
    in ``gray``, the survivors (both passes converged, ``p1`` inside the image and the
    forward-backward error ``|p2 - p0|`` below ``fb_max_px``) and which ``p1`` lie inside the
    image."""
    h, w = gray.shape
    p0 = np.ascontiguousarray(p0, np.float32)
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(prev, gray, p0.reshape(-1, 1, 2), None, **lk)
    p1 = p1.reshape(-1, 2)
    inside = (p1[:, 0] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] >= 0) & (p1[:, 1] <= h - 1)
    ok = (st1.ravel() == 1) & inside
    back = np.flatnonzero(ok)
    if len(back):
        p2, st2, _ = cv2.calcOpticalFlowPyrLK(gray, prev, p1[back].reshape(-1, 1, 2), None, **lk)
        d = p2.reshape(-1, 2) - p0[back]
        # np.linalg.norm(d, axis=1) (test_forward_backward_matches_two_full_calls)
        fb = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
        ok[back] = (st2.ravel() == 1) & (fb < fb_max_px)
    return p1, ok, inside
