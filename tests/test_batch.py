"""Batch trials: the Cartesian product, per-trial files, the summary, resume, faults, Ctrl-C.

The trials are short truth trials in the default corridor at a quarter of its size and at the
rovers' top speed (1.5 m/s): seed 2 reaches the goal (about 6 simulated seconds) and seed 3
enters on a collision course (it ends at its first tick), so each configuration has one success
and one failure.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
from batch_helpers import fault_configs
from hypothesis import given, settings
from hypothesis import strategies as st

from trials.batch import keys
from trials.batch.progress import BatchProgress
from trials.batch.runner import BatchError, run_batch
from trials.batch.summary import wilson_interval
from trials.cli.main import main
from trials.sim.config import TrialConfig, default_supervisor_config
from worlds.loader import load_world


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def pixel_batch(tmp_path_factory):
    """2 seeds x 2 values of camera.pixel_std through the command line, run twice."""
    out = tmp_path_factory.mktemp("batch") / "b"
    argv = ["batch", "--seeds", "7:9", "--set", "camera.pixel_std=0,4", "--set",
            "perception=truth", "--set", "scale=0.3", "--set", "speed=2", "--workers", "2",
            "--out", str(out)]
    assert main(argv) == 0
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("trials/*/result.json")}
    second = io.StringIO()
    with contextlib.redirect_stdout(second):
        assert main(argv) == 0
    return out, stamps, second.getvalue()


def test_the_threshold_line_is_printed_for_swept_keys_only(pixel_batch) -> None:
    """``camera.pixel_std=0,4`` is swept and gets its line; ``scale`` and ``speed``, given one
    value each, are fixed settings and get none."""
    *_, printed = pixel_batch
    lines = [line for line in printed.splitlines() if "success" in line and ":" in line]
    assert [line.split(":")[0] for line in lines] == ["camera.pixel_std"]


def test_two_seeds_by_two_pixel_noise_levels_give_four_results_and_a_consistent_summary(
        pixel_batch, capsys) -> None:
    out, stamps, _ = pixel_batch
    rows = _csv(out / "trials.csv")
    assert len(rows) == 4 and len(stamps) == 4
    assert sorted((r["camera.pixel_std"], r["seed"]) for r in rows) == [
        ("0", "7"), ("0", "8"), ("4", "7"), ("4", "8")]
    for r in rows:  # each row is its trial's result.json
        saved = json.loads((out / "trials" / r["id"] / "result.json").read_text())
        assert saved["row"]["outcome"] == r["outcome"]
        assert saved["settings"]["pixel_std"] == float(r["camera.pixel_std"])
    assert {r["outcome"] for r in rows if r["seed"] == "7"} == {"goal"}
    assert {r["outcome"] for r in rows if r["seed"] == "8"} == {"collision"}  # the vine
    summary = _csv(out / "summary.csv")
    assert len(summary) == 2
    for s in summary:  # the summary's rate is recounted from the trial rows
        mine = [r for r in rows if r["camera.pixel_std"] == s["camera.pixel_std"]]
        wins = sum(r["success"] == "True" for r in mine)
        assert int(s["successes"]) == wins and float(s["success_rate"]) == wins / len(mine)
        assert int(s["collisions"]) == sum(int(r["collisions"]) for r in mine)
    assert (out / "robustness_camera.pixel_std.png").stat().st_size > 5000


def test_rerunning_the_same_batch_runs_nothing(pixel_batch) -> None:
    out, stamps, printed = pixel_batch
    assert {p: p.stat().st_mtime_ns for p in out.glob("trials/*/result.json")} == stamps
    assert "4 trials (0 run, 4 already done, 0 failed)" in printed


def test_wilson_interval_matches_the_score_formula() -> None:
    z = 1.959963984540054
    for k, n in ((9, 10), (0, 10), (10, 10), (37, 50)):
        p = k / n
        centre, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        lo, hi = wilson_interval(k, n)
        assert lo == pytest.approx((centre - half) / (1 + z * z / n), abs=1e-9)
        assert hi == pytest.approx((centre + half) / (1 + z * z / n), abs=1e-9)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_a_raising_trial_and_a_killed_worker_are_one_failed_row_each(tmp_path) -> None:
    configs, labels = fault_configs()
    result = run_batch(configs, labels=labels, workers=2, out=tmp_path)
    by_case = {r["case"]: r for r in result.rows}
    assert [r["case"] for r in result.rows] == ["ok", "raises", "sigkill", "ok2"]
    assert by_case["raises"]["status"] == "failed"
    assert "raised RuntimeError: controller failed on purpose" in by_case["raises"]["error"]
    assert by_case["sigkill"]["status"] == "failed"
    assert "SIGKILL" in by_case["sigkill"]["error"]
    assert (by_case["ok"]["status"], by_case["ok"]["outcome"]) == ("ok", "collision")
    assert (by_case["ok2"]["status"], by_case["ok2"]["outcome"]) == ("ok", "timeout")
    assert by_case["ok2"]["time_s"] == pytest.approx(1.0, abs=0.05)
    assert sum(s["failed"] for s in result.summary) == 2
    assert len(list(tmp_path.glob("trials/*/result.json"))) == 4  # failures recorded too
    again = run_batch(configs, labels=labels, out=tmp_path, plots=False)
    assert again.ran == 0 and again.skipped == 4
    # --retry-failed runs the two failed trials again and leaves the finished ones alone
    results = {r["case"]: tmp_path / "trials" / r["id"] / "result.json" for r in result.rows}
    stamps = {case: f.stat().st_mtime_ns for case, f in results.items()}
    retried = run_batch(configs, labels=labels, workers=2, out=tmp_path, plots=False,
                        retry_failed=True)
    assert retried.ran == 2 and retried.skipped == 2
    assert [r["status"] for r in retried.rows] == ["ok", "failed", "failed", "ok"]
    changed = {case for case, f in results.items() if f.stat().st_mtime_ns != stamps[case]}
    assert changed == {"raises", "sigkill"}


def test_a_leftover_partial_file_is_not_a_finished_trial(tmp_path) -> None:
    config = TrialConfig(scale=0.3, perception="truth", seed=8, render_frames=False)
    from trials.batch.task import trial_id

    folder = tmp_path / "trials" / trial_id(config)
    folder.mkdir(parents=True)
    (folder / ".result.json.99.partial").write_text('{"row": {"status": "ok"')
    result = run_batch([config], out=tmp_path, labels=[{"seed": 8}], plots=False)
    assert result.ran == 1 and result.rows[0]["outcome"] == "collision"


@pytest.mark.parametrize("damage", ['{"row": {"status": "ok"', "", '{"row": 5}', "[]",
                                    '{"row": {"status": 1}, "labels": {}}', "\udcff",
                                    "edited: no success", "edited: success null",
                                    "edited: time_s text"])
def test_a_damaged_result_json_is_run_again(tmp_path, caplog, damage) -> None:
    """A resumed batch read a damaged result.json as an unnamed JSON error or an internal
    error; now the trial runs again and its result replaces the file."""
    config = TrialConfig(scale=0.3, perception="truth", seed=8, render_frames=False)
    from trials.batch.task import trial_id

    f = tmp_path / "trials" / trial_id(config) / "result.json"
    f.parent.mkdir(parents=True)
    if damage.startswith("edited"):  # a real result with one field removed or retyped
        good = run_batch([config], out=tmp_path / "good", labels=[{"seed": 8}], plots=False)
        saved = json.loads((tmp_path / "good" / "trials" / good.rows[0]["id"] /
                            "result.json").read_text())
        field = damage.split()[-2] if damage.split()[1] != "no" else damage.split()[-1]
        if damage.split()[1] == "no":
            del saved["row"][field]
        else:
            saved["row"][field] = None if damage.endswith("null") else "NaN-ish"
        damage = json.dumps(saved)
    f.write_text(damage, encoding="utf-8", errors="surrogateescape")
    with caplog.at_level("WARNING", logger="trials.batch.runner"):
        result = run_batch([config], out=tmp_path, labels=[{"seed": 8}], plots=False)
    assert result.ran == 1 and result.rows[0]["outcome"] == "collision"
    assert f"{f}: not a trial's result" in caplog.text
    assert json.loads(f.read_text())["row"]["outcome"] == "collision"


def test_a_folder_in_place_of_result_json_is_refused(tmp_path) -> None:
    config = TrialConfig(scale=0.3, perception="truth", seed=8, render_frames=False)
    from trials.batch.task import trial_id

    f = tmp_path / "trials" / trial_id(config) / "result.json"
    f.mkdir(parents=True)
    with pytest.raises(BatchError, match="result.json: is not a file"):
        run_batch([config], out=tmp_path, labels=[{"seed": 8}], plots=False)
    assert not (tmp_path / "trials.csv").exists()


def test_sweep_keys_reach_the_config() -> None:
    [c1, c2], _ = keys.product(TrialConfig(), [("camera.latency_frames", [2]),
                                               ("supervisor.safety_radius", [0.3]),
                                               ("odometry.v_std", [0.0])], [5, 6])
    assert c1.camera_noise_model().latency_frames == 2 and (c1.seed, c2.seed) == (5, 6)
    assert c1.supervisor.safety_radius == 0.3
    world_default = default_supervisor_config(load_world(c1.world))
    assert c1.supervisor.circling_radius == world_default.circling_radius
    assert c1.odometry_noise.v_std == 0.0
    assert c1.odometry_noise.omega_std == TrialConfig().odometry_noise.omega_std


def test_vision_keys_sweep_the_estimators_settings_as_typed_values() -> None:
    """``--set vision.GROUP.FIELD=...`` reaches ``TrialConfig.vision`` with the value typed
    by the estimator's field (a JSON array for a tuple, split at the commas outside brackets),
    each value its own trial id, and a bad key or value is refused naming it."""
    from trials.batch.task import trial_id
    from vision.estimator import EstimatorConfig

    key, values = keys.parse_set("vision.loom.fit_window_s=0.27,1")
    assert (key, values) == ("vision.loom.fit_window_s", [0.27, 1.0])
    assert keys.parse_set("vision.tracker.detector.grid=[8,6],[4, 3]")[1] == [(8, 6), (4, 3)]
    configs, labels = keys.product(TrialConfig(), [(key, values),
                                                   ("supervisor.safety_radius", [0.3])], [4])
    assert [c.vision.loom.fit_window_s for c in configs] == [0.27, 1.0]
    default = EstimatorConfig()
    assert configs[1].vision.tracker == default.tracker  # the other settings stay the defaults
    assert configs[1].supervisor.safety_radius == 0.3
    assert labels[1] == {key: 1.0, "supervisor.safety_radius": 0.3, "seed": 4}
    assert len({trial_id(c) for c in configs} | {trial_id(replace(configs[0], vision=None))}) == 3
    for text, message in [("vision.loom.fit_window=1", "unknown field 'fit_window' of LoomConfig"),
                          ("vision.loom.fit_window_s=abc", "must be a number, got 'abc'"),
                          ("vision.loom.fit_window_s=-1",
                           "fit_window_s must be a finite number > 0"),
                          ("vision.loom.fit_window_s=1e308",
                           "fit_window_s must be a finite number <= 60"),
                          ("vision.loom=1", "is a group of settings"),
                          ("vision.tracker.detector.grid=[8]", "an array of 2")]:
        with pytest.raises(keys.SweepKeyError, match=message):
            keys.parse_set(text)


def test_a_text_supervisor_key_parses_as_text() -> None:
    """``--set supervisor.collision_target=feature`` (docs/populations.md): the value is
    parsed by the field's type, text here, not as a number."""
    key, values = keys.parse_set("supervisor.collision_target=next,feature")
    assert (key, values) == ("supervisor.collision_target", ["next", "feature"])
    [c], _ = keys.product(TrialConfig(), [(key, ["feature"])], [0])
    assert c.supervisor.collision_target == "feature"
    with pytest.raises(keys.SweepKeyError, match="collision_target"):
        keys.product(TrialConfig(), [(key, ["sonar"])], [0])


@pytest.mark.parametrize("argv, message", [
    (["--seeds", "0:99999999999999999999"], "--seeds 0:99999999999999999999: seeds must be <= "
                                            "9223372036854775807"),
    (["--seeds", "0:10000000"], "10000000 seeds, more than a batch's 100000 trials"),
    (["--seeds", "0:50000", "--set", "camera.pixel_std=0,1,2"],
     "the batch has 150000 trials (50000 seeds x 3 camera.pixel_std), more than 100000"),
    (["--set", "camera.nothing=1"], "--set camera.nothing: unknown camera setting; known: "
                                  "camera.pixel_std"),
    (["--set", "vision.loom.fit_window_s=0"], "--set vision.loom.fit_window_s=0 rejected: loom "
                                                   "fit_window_s must be a finite number > 0"),
    (["--set", "camera.pixel_std=a"], "--set camera.pixel_std: 'a' is not a number"),
    (["--set", "latency_frames=1.5"], "--set latency_frames: '1.5' is not an integer"),
    (["--set", "perception=sonar"], "perception"),
    (["--set", "camera.pixel_std=-1"], "pixel_std must be a finite number >= 0"),
    (["--seeds", "5:5"], "--seeds 5:5: the seed range is empty"),
    (["--backend", "ray", "--address", "127.0.0.1:9"], "cannot reach a Ray cluster"),
])
def test_bad_input_is_one_error_line_before_any_trial(tmp_path, capsys, argv, message) -> None:
    if "ray" in argv:
        pytest.importorskip("ray", reason="Ray has no wheel for this Python")
    out = tmp_path / "b"
    with pytest.raises(SystemExit) as exc:
        main(["batch", "--seeds", "0:2", *argv, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 1 and len(err.splitlines()) == 1, err
    assert err.startswith("loomlab batch: error:") and message in err
    assert not (out / "trials").exists()


@pytest.mark.parametrize("seeds, announced", [("0:5000", True), ("0:4999", False)])
def test_a_large_batch_says_it_is_preparing_before_its_checks(tmp_path, capsys, seeds,
                                                              announced) -> None:
    """Preparing 100,000 trials takes about a minute; that minute is not silent. The line
    comes before the checks, so a bad setting's error follows it."""
    with pytest.raises(SystemExit) as exc:
        main(["batch", "--seeds", seeds, "--set", "world=nope", "--out", str(tmp_path / "b")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 1 and "world=nope" in lines[-1]
    n = int(seeds.split(":")[1])
    assert lines[:-1] == ([f"loomlab batch: preparing {n} trials (their settings, ids and "
                           "stored results) ..."] if announced else [])


def test_a_worker_whose_driver_has_gone_ends_without_a_traceback(monkeypatch) -> None:
    """After a Ctrl-C the driver no longer reads: the worker's result (larger than a pipe's
    buffer) meets a closed pipe, and the worker ends quietly instead of printing a
    BrokenPipeError over the driver's one-line message."""
    import multiprocessing

    import trials.batch.local as local

    monkeypatch.setattr(local, "run_trial_task", lambda config: {"id": "x", "log": "y" * 10**6})
    recv, send = multiprocessing.Pipe(duplex=False)
    recv.close()
    previous = signal.getsignal(signal.SIGINT)
    try:
        local._worker(send, None)  # type: ignore[arg-type]
    finally:
        signal.signal(signal.SIGINT, previous)
    assert send.closed



def test_a_worker_forked_as_the_driver_stops_ends_without_a_traceback(capsys) -> None:
    """The forkserver's hook (inherited by each worker it forks): the EOFError of a trial's
    pipe closed by a driver that stopped, or a BrokenPipeError, prints nothing; any other
    error prints its traceback as Python does. The preload installs it (a fresh process: the
    preload also ignores SIGINT, which this one must not)."""
    from trials.batch.local import driver_gone_hook

    for exc in (EOFError("Ran out of input"), BrokenPipeError(32, "Broken pipe")):
        driver_gone_hook(type(exc), exc, None)
    assert capsys.readouterr().err == ""
    try:
        raise ValueError("a real failure")
    except ValueError as exc:
        driver_gone_hook(ValueError, exc, exc.__traceback__)
    err = capsys.readouterr().err
    assert err.startswith("Traceback") and "ValueError: a real failure" in err
    done = subprocess.run([sys.executable, "-c", "import sys, trials.forkserver_preload; "
                           "from trials.batch.local import driver_gone_hook; "
                           "assert sys.excepthook is driver_gone_hook"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stderr == "", done.stderr


#: a driver that stops right after the forkserver forked its worker: it sends the worker
#: nothing (CPython's forkserver protocol, as ``multiprocessing.forkserver`` speaks it)
GONE_DRIVER = """
import multiprocessing as mp, multiprocessing.forkserver as fs, os, sys, time

def main():
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload([sys.argv[1]])
    p = ctx.Process(target=time.sleep, args=(0,))
    p.start()
    p.join()  # the forkserver runs
    parent_r, child_w = os.pipe()
    child_r, parent_w = os.pipe()
    r, w = fs._forkserver.connect_to_new_process([child_r, child_w])  # it forks a worker
    os.close(child_r)
    os.close(child_w)
    fs.read_signed(r)  # the worker's pid
    os.close(w)
    os.close(parent_w)  # and the driver is gone before it sends the trial
    time.sleep(1.0)  # the worker's stderr is this process's

if __name__ == "__main__":
    main()
"""


@pytest.mark.parametrize("preload, traceback", [("json", True),
                                                ("trials.forkserver_preload", False)])
def test_the_race_of_a_worker_forked_as_the_driver_stops(tmp_path, preload, traceback) -> None:
    """The race behind a rare traceback under Ctrl-C (``EOFError: Ran out of input`` from a
    worker that the forkserver forked just as the driver stopped), made deterministic: with
    a plain preload the worker prints it; with loomlab's, nothing."""
    script = tmp_path / "gone_driver.py"
    script.write_text(GONE_DRIVER)
    done = subprocess.run([sys.executable, str(script), preload], capture_output=True,
                          text=True, timeout=120, cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 0
    assert ("EOFError" in done.stderr) is traceback, done.stderr
    assert ("Traceback" in done.stderr) is traceback, done.stderr

def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_stops_the_batch_and_keeps_the_finished_trials(tmp_path) -> None:
    out = tmp_path / "b"
    cmd = [sys.executable, "-m", "trials.cli.main", "batch", "--seeds", "2:6", "--set",
           "perception=truth", "--set", "scale=0.3", "--set", "speed=2", "--workers", "1",
           "--out", str(out)]
    # preexec_fn: Ctrl-C as in a terminal even when this test runs in a background job, which
    # starts with SIGINT ignored (and a child keeps that: Python would not raise
    # KeyboardInterrupt).
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, preexec_fn=_default_sigint)
    deadline = time.monotonic() + 120
    while not list(out.glob("trials/*/result.json")) and time.monotonic() < deadline:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert b"interrupted" in err and b"Traceback" not in err
    done = sorted(p.parent.name for p in out.glob("trials/*/result.json"))
    assert 1 <= len(done) < 4
    assert sorted(r["id"] for r in _csv(out / "trials.csv")) == done
    assert not list(out.rglob(".*.tmp*"))  # no temporary file left


def test_a_local_worker_ignores_ctrl_c_from_its_first_instruction() -> None:
    """A worker forked by the local backend's forkserver ignores SIGINT before any of its own
    code runs (a Ctrl-C that reached a starting worker printed a traceback in CI). The target
    raises SIGINT in itself: with Python's default handler it ends in KeyboardInterrupt, exit
    code 1, as the reference, a plain fork of the same driver, shows. It runs in a fresh
    interpreter with SIGINT at its default (a background job's ignored SIGINT would reach the
    forkserver and hide the defect) and a forkserver of its own."""
    code = ("import multiprocessing as mp, signal\n"
            "from trials.batch.local import _context\n"
            "for ctx in (_context(), mp.get_context('fork')):\n"
            "    p = ctx.Process(target=signal.raise_signal, args=(signal.SIGINT,))\n"
            "    p.start(); p.join(30); print(p.exitcode)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, preexec_fn=_default_sigint)
    assert done.stdout.split() == ["0", "1"], done.stderr


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=40))
def test_any_set_text_parses_or_is_one_sweep_key_error(text: str) -> None:
    try:
        key, values = keys.parse_set(text)
    except keys.SweepKeyError as exc:
        assert "\n" not in str(exc) or "\n" in text
    else:
        assert (key in keys.sweep_keys() or key.startswith("vision.")) and values


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=40))
def test_any_vision_set_text_parses_or_is_one_sweep_key_error(text: str) -> None:
    """``vision.*`` values are JSON checked against the estimator's settings: whatever the
    text, a typed value of an existing setting or one SweepKeyError line."""
    from vision.estimator import EstimatorConfig

    try:
        key, values = keys.parse_set("vision." + text)
    except keys.SweepKeyError as exc:
        assert "\n" not in str(exc) or "\n" in text
    else:
        [config], _ = keys.product(TrialConfig(), [(key, values[:1])], [0])
        assert isinstance(config.vision, EstimatorConfig)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(min_value=0, max_value=1e6, allow_nan=False), min_size=1,
                max_size=5, unique=True))
def test_numeric_values_round_trip(values: list[float]) -> None:
    key, parsed = keys.parse_set("camera.pixel_std=" + ",".join(repr(v) for v in values))
    assert (key, parsed) == ("camera.pixel_std", values)


def test_the_progress_line_counts_done_and_failed_and_estimates_the_rest() -> None:
    stream = io.StringIO()
    bar = BatchProgress(stream=stream)
    bar._t0 -= 10.0  # ten seconds into the batch
    bar(2, 1, 6, 3)
    line = stream.getvalue().strip()
    assert "2/6 done, 1 failed, 3 skipped, 0m10s elapsed, ETA 0m20s" in line
    assert "ETA ?" in bar.line(0, 0, 6)


def test_a_batch_in_which_every_trial_failed_exits_1(tmp_path, capsys) -> None:
    """It exited 0, as if the steering had been measured."""
    from batch_helpers import FAULTS

    out = tmp_path / "b"
    with pytest.raises(SystemExit) as exc:
        main(["batch", "--seeds", "0:2", "--set", "perception=truth", "--set", "scale=0.3",
              "--set", "timeout_s=1", "--set", f"controller={FAULTS}:raises", "--workers", "2",
              "--no-plots", "--out", str(out)])
    err = capsys.readouterr().err
    assert exc.value.code == 1
    assert "loomlab batch: error: every trial failed; the first (s0000-" in err
    assert "controller failed on purpose" in err
    assert len(_csv(out / "trials.csv")) == 2  # the failures are kept, as for any batch
