"""Shared, expensive results: each closed-loop run the tests share is computed once."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import pytest

from trials.analysis.gap import gap_report
from trials.sim.trial import TrialConfig, TrialResult

# the checks shared by the ROS bag tests report their failing values as the tests' own asserts
pytest.register_assert_rewrite("rosbag_helpers")


@cache
def _seed_arms(seed: int) -> tuple[dict[str, Any], dict[str, TrialResult]]:
    """``gap_report(TrialConfig(seed=seed))``: the truth, vision and blind arms of one seed with
    every other setting at its default (those of ``loomlab run --seed S --no-video``)."""
    return gap_report(TrialConfig(seed=seed))


@pytest.fixture(scope="session")
def seed_arms() -> Callable[[int], tuple[dict[str, Any], dict[str, TrialResult]]]:
    """The cached :func:`_seed_arms`: ``seed_arms(0)`` runs the three arms once per session."""
    return _seed_arms


@pytest.fixture(scope="session")
def sim(tmp_path_factory: pytest.TempPathFactory):
    """A short vision trial, its stream, and the ROS 2 bag loomlab's recorder wrote of it
    (``rosbag_helpers.simulate``): run once for tests/test_rosbag.py and
    tests/test_rosbag_ros1.py."""
    from rosbag_helpers import simulate

    return simulate(tmp_path_factory.mktemp("sim") / "trial_bag")


@pytest.fixture(scope="session")
def jpeg_sim(tmp_path_factory: pytest.TempPathFactory):
    """The trial of :func:`sim` with a camera that streams JPEG at quality 90, its stream
    (each frame sample with the camera's bytes), and the ROS 2 bag loomlab's recorder wrote of
    it with JPEG frames."""
    from rosbag_helpers import simulate

    return simulate(tmp_path_factory.mktemp("jpeg_sim") / "trial_bag", jpeg_quality=90)
