"""Soak: 300 short truth trials in one process neither leak memory, files nor PyBullet clients.

The harness is ``bench/soak.py`` (``bench/soak.py --trials 1000`` prints the figures); the
slow test runs 300 trials and a fast one 20, both asserting against the state after the
warm-up trials.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location(
    "loomlab_bench_soak", Path(__file__).resolve().parents[1] / "bench" / "soak.py")
soak_module = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(soak_module)  # type: ignore[union-attr]


def _check(figures: dict, rss_limit: float) -> None:
    assert figures["rss_growth_frac"] < rss_limit, figures
    assert figures["open_files"][1] <= figures["open_files"][0], figures
    assert figures["fds"][1] <= figures["fds"][0], figures
    assert figures["pybullet_clients"] == [0, 0], figures
    assert sum(figures["outcomes"].values()) == figures["trials"]


def test_short_soak_leaves_no_client_or_file_behind():
    _check(soak_module.soak(20, 5, timeout_s=0.5), rss_limit=0.05)


@pytest.mark.slow
def test_soak_300_trials_rss_growth_under_five_percent():
    _check(soak_module.soak(300, 50, timeout_s=1.0), rss_limit=0.05)
