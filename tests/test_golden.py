"""A stored golden result: seed 0 in the default corridor, with truth and with vision
perception (the settings of ``loomlab run --seed 0 --no-video``), must keep driving the same
path, switching at the same ticks and measuring the same figures.

A change that alters behaviour on purpose regenerates the file and says so in its commit::

    LOOMLAB_UPDATE_GOLDEN=1 .venv/bin/python -m pytest tests/test_golden.py

The tolerances (0.1 mm, 0.1 mrad, relative 1e-6) absorb floating-point differences between
machines, never a change of logic: any change of a decision moves the path by centimetres.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from trials.sim.trial import Trial, TrialConfig

GOLDEN = Path(__file__).parent / "data" / "golden_seed0.json"
VOLATILE = ("wall_s", "rtf")


def _record(perception: str) -> dict[str, Any]:
    result = Trial(TrialConfig(seed=0, perception=perception)).run()
    log = result.logs["follower"]
    return {"outcome": result.outcome, "collided_with": result.collided_with,
            "metrics": {k: v for k, v in result.metrics.items() if k not in VOLATILE},
            "t": log.t, "pose": [[round(c, 9) for c in p] for p in log.pose], "mode": log.mode}


def _close(a: Any, b: Any, rel: float = 1e-6) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], rel) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y, rel) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float | int) and not isinstance(b, bool):
        return bool(np.isclose(a, b, rtol=rel, atol=1e-9))
    return a == b


@pytest.mark.parametrize("perception", ["truth", "vision"])
def test_seed_0_matches_the_stored_golden_result(perception: str) -> None:
    got = _record(perception)
    if os.environ.get("LOOMLAB_UPDATE_GOLDEN"):
        data = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        data[perception] = got
        GOLDEN.write_text(json.dumps(data, indent=0, sort_keys=True) + "\n")
        pytest.skip("golden result rewritten")
    want = json.loads(GOLDEN.read_text())[perception]
    assert (got["outcome"], got["collided_with"]) == (want["outcome"], want["collided_with"])
    assert got["mode"] == want["mode"]
    assert np.array_equal(got["t"], want["t"])
    dev = np.abs(np.asarray(got["pose"]) - np.asarray(want["pose"]))
    assert dev[:, :2].max() < 1e-4 and dev[:, 2].max() < 1e-4, dev.max(axis=0)
    for key in want["metrics"]:
        assert _close(got["metrics"][key], want["metrics"][key]), key
    assert got["metrics"].keys() == want["metrics"].keys()
