"""Batch bookkeeping without trials: the summary of hand-made rows, the seed and size limits at
their boundaries, ``--set`` values, and the rows a resumed batch reads back.

Every expectation is worked out by hand (or from the Wilson score formula, docs/math.md), not
by the code under test.
"""

from __future__ import annotations

import json
import math

import pytest

from robots.camera import CameraIntrinsics
from robots.odometry import OdometryNoiseModel
from trials.batch import keys
from trials.batch.keys import SweepKeyError, _split_values
from trials.batch.runner import MAX_RESULT_BYTES, _row_problem, _stored_row, derive_labels
from trials.batch.summary import summarize, table
from trials.batch.task import failed_row
from trials.sim.config import MAX_SEED, TrialConfig

Z95 = 1.959963984540054


def _wilson(k: int, n: int) -> tuple[float, float]:
    p = k / n
    centre, half = p + Z95**2 / (2 * n), Z95 * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n))
    return (centre - half) / (1 + Z95**2 / n), (centre + half) / (1 + Z95**2 / n)


def _ok(success: bool, collisions: int, max_dev: float, **more) -> dict:
    return {"status": "ok", "error": "", "outcome": "goal" if success else "collision",
            "success": success, "collisions": collisions, "time_s": 5.0,
            "min_clearance_m": 0.1, "mean_dev_m": max_dev / 2, "max_dev_m": max_dev,
            "tau_median_rel_err": None, "vision_share": None, "rtf": 2.0, "wall_s": 1.0,
            "host": "h", **more}


def _failed(**labels) -> dict:
    row = failed_row("RuntimeError: boom")
    row.pop("detail")
    return {**row, **labels}


def test_summary_rates_and_interval_are_over_the_completed_trials_only() -> None:
    """k=1: three completed trials (2 successes, one collision) and one failed trial; the rate
    is 2/3 and the interval Wilson's for 2 of 3, not of 4; the deviation is the largest."""
    rows = [_ok(True, 0, 0.2, k=1, seed=0), _ok(False, 1, 0.5, k=1, seed=1),
            _failed(k=1, seed=2), _ok(True, 0, 0.1, k=1, seed=3),
            _ok(False, 1, 0.3, k=2, seed=0)]
    s1, s2 = summarize(rows, ["k"])
    assert (s1["k"], s1["trials"], s1["ok"], s1["failed"], s1["successes"]) == (1, 4, 3, 1, 2)
    assert s1["success_rate"] == pytest.approx(2 / 3)
    lo, hi = _wilson(2, 3)
    assert (s1["success_lo"], s1["success_hi"]) == (pytest.approx(lo), pytest.approx(hi))
    assert s1["collisions"] == 1
    assert s1["max_dev_m"] == pytest.approx(0.5)
    assert s1["mean_dev_m"] == pytest.approx((0.1 + 0.25 + 0.05) / 3)
    assert (s2["k"], s2["ok"], s2["successes"], s2["success_rate"]) == (2, 1, 0, 0.0)
    assert s2["success_lo"] == pytest.approx(0.0, abs=1e-12)
    assert s2["success_hi"] == pytest.approx(_wilson(0, 1)[1])


def test_the_largest_seed_is_accepted_and_one_past_it_refused() -> None:
    top = MAX_SEED  # documented: a signed 64-bit number, 2**63 - 1
    assert top == 2**63 - 1
    assert keys.parse_seeds(f"{top - 1}:{top + 1}") == range(top - 1, top + 1)
    assert keys.parse_seeds(str(top)) == range(top, top + 1)
    with pytest.raises(SweepKeyError, match="<="):
        keys.parse_seeds(f"{top - 1}:{top + 2}")
    with pytest.raises(SweepKeyError, match="<="):
        keys.parse_seeds(str(top + 1))


def test_a_batch_of_exactly_the_most_trials_is_accepted() -> None:
    most = keys.MAX_BATCH_TRIALS
    assert len(keys.parse_seeds(f"10:{10 + most}")) == most
    with pytest.raises(SweepKeyError, match="more than"):
        keys.parse_seeds(f"10:{11 + most}")
    assert keys.check_batch_size(7, [("speed", [0.5, 1.0, 1.5]), ("leader", [True, False])]) \
        == 42
    half = most // 2
    assert keys.check_batch_size(half, [("speed", [0.5, 1.0])]) == 2 * half
    assert keys.check_batch_size(most, []) == most
    with pytest.raises(SweepKeyError, match="split it"):
        keys.check_batch_size(half + 1, [("speed", [0.5, 1.0])])


def test_a_value_given_twice_is_refused_also_when_spelt_differently() -> None:
    assert keys.parse_set("speed=0.5,1") == ("speed", [0.5, 1.0])
    for text in ("speed=1,1.0", "leader=true,yes", "world=a,a"):
        with pytest.raises(SweepKeyError, match="given twice"):
            keys.parse_set(text)


def test_sweeping_the_image_size_or_fov_drops_the_given_intrinsics() -> None:
    """A config with explicit intrinsics swept over ``width`` or ``hfov_deg`` takes the swept
    value (the intrinsics from a file no longer describe that camera)."""
    base = TrialConfig(camera_intrinsics=CameraIntrinsics.from_fov(320, 240, 90.0))
    wide = keys.apply(base, {"width": 640})
    assert wide.camera_intrinsics is None
    assert (wide.intrinsics().width, wide.intrinsics().height) == (640, 240)
    narrow = keys.apply(base, {"camera.hfov_deg": 60.0})
    assert narrow.camera_intrinsics is None
    # fx = (w/2) / tan(hfov/2) for the 320 px wide image
    assert narrow.intrinsics().fx == pytest.approx(160.0 / math.tan(math.radians(30.0)))


def _row() -> dict:
    return _ok(True, 0, 0.2)


def test_a_complete_row_has_no_problem() -> None:
    assert _row_problem(_row()) is None
    assert _row_problem(_failed()) is None


@pytest.mark.parametrize("field", ["time_s", "mean_dev_m", "max_dev_m", "rtf", "wall_s"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_stored_row_with_a_non_finite_number_is_refused(field, bad) -> None:
    assert _row_problem({**_row(), field: bad}) == f"field {field} is {bad!r}"


def test_a_stored_row_is_read_back_without_its_old_labels(tmp_path) -> None:
    """The labels a result.json was written with are dropped: the resuming batch labels the
    row as in its own sweep."""
    f = tmp_path / "result.json"
    labels = {"camera.pixel_std": 4.0, "seed": 7}
    f.write_text(json.dumps({"row": {**_row(), **labels}, "labels": labels}), encoding="utf-8")
    assert _stored_row(f) == _row()
    f.write_text(json.dumps({"row": {**_row(), "time_s": math.nan}, "labels": {}}),
                 encoding="utf-8")
    assert _stored_row(f) is None  # damaged: the trial runs again


def test_values_are_split_at_commas_outside_lists_and_objects() -> None:
    assert _split_values('{"a": 1, "b": [2, 3]},[4,5],x') == ['{"a": 1, "b": [2, 3]}', "[4,5]",
                                                               "x"]
    assert _split_values("1,,2") == ["1", "", "2"]


def test_the_odometry_key_switches_the_noise_model_whole() -> None:
    perfect = keys.apply(TrialConfig(), {"odometry": "none"})
    assert perfect.odometry_noise == OdometryNoiseModel(0.0, 0.0, 1, 0.0, 0.0, 0.0)
    back = keys.apply(perfect, {"odometry": "default"})
    assert back.odometry_noise == OdometryNoiseModel()


@pytest.mark.parametrize(("field", "bad"), [("collisions", True), ("collisions", 1.0),
                                            ("success", 1), ("outcome", None),
                                            ("min_clearance_m", "0.1")])
def test_a_stored_row_with_a_field_of_the_wrong_type_is_refused(field, bad) -> None:
    assert _row_problem({**_row(), field: bad}) == f"field {field} is {bad!r}"


def test_an_oversized_result_file_is_not_read_back(tmp_path) -> None:
    f = tmp_path / "result.json"
    pad = "x" * (MAX_RESULT_BYTES + 1)
    f.write_text(json.dumps({"row": _row(), "labels": {}, "pad": pad}), encoding="utf-8")
    assert _stored_row(f) is None
    f.write_text(json.dumps({"row": _row(), "labels": {}, "pad": "x"}), encoding="utf-8")
    assert _stored_row(f) == _row()


@pytest.mark.parametrize("text", ["-1:3", "-1", "-5:-2"])
def test_negative_seeds_are_refused_by_the_seed_range(text) -> None:
    with pytest.raises(SweepKeyError, match=">= 0"):
        keys.parse_seeds(text)


def test_derived_labels_are_the_settings_that_differ() -> None:
    configs = [TrialConfig(speed=s, seed=n) for s in (0.5, 1.0) for n in (3, 4)]
    assert derive_labels(configs) == [{"speed": 0.5, "seed": 3}, {"speed": 0.5, "seed": 4},
                                      {"speed": 1.0, "seed": 3}, {"speed": 1.0, "seed": 4}]
    assert derive_labels([TrialConfig(seed=1), TrialConfig(seed=2)]) == [{"seed": 1},
                                                                         {"seed": 2}]


@pytest.mark.parametrize(("text", "value"), [("true", True), ("Yes", True), ("1", True),
                                             ("on", True), ("false", False), ("NO", False),
                                             ("0", False), ("off", False)])
def test_boolean_values_take_each_documented_word(text, value) -> None:
    assert keys.parse_value("leader", text) is value


def test_a_configuration_whose_trials_all_failed_prints_dashes() -> None:
    summary = summarize([_failed(k=1, seed=0), _failed(k=1, seed=1)], ["k"])
    head, line = table(summary, ["k"]).splitlines()
    assert head.split()[:4] == ["k", "n", "failed", "success"]
    assert line.split() == ["1", "0", "2", "-", "-", "0", "-", "-", "-", "-"]
