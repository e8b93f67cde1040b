"""What ``loomlab batch`` prints, returns and passes on, with a stand-in for its trials.

``trials.cli.batch.run_batch`` is replaced by a stand-in that records what the command gave
it and returns rows built by hand from each trial's labels (which trials succeed, which fail
to run, is a rule of the test), summarised as ``run_batch`` summarises them. So the success
rates are worked out by hand, and each printed line below is written out from them. The real
batch, end to end, is tests/test_batch.py's (short truth trials).
"""

from __future__ import annotations

import io
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

import trials.cli.batch as batch
from tests.cli_helpers import fail
from trials.batch.runner import BatchResult
from trials.batch.summary import summarize
from trials.cli.main import main

Labels = dict[str, Any]


class _Batch:
    """A stand-in ``run_batch``: one row per configuration, ``wins(labels)`` says whether the
    trial reached the goal and ``fails(labels)`` whether it failed to run; ``skipped`` of them
    count as already done. ``before`` runs first (an interrupt, a finished trial's file)."""

    def __init__(self, wins: Callable[[Labels], bool] = lambda lab: True,
                 fails: Callable[[Labels], bool] = lambda lab: False, skipped: int = 0,
                 before: Callable[[Path], None] | None = None) -> None:
        self.wins, self.fails, self.skipped, self.before = wins, fails, skipped, before
        self.calls: list[dict[str, Any]] = []
        self.result: BatchResult | None = None

    def __call__(self, configs: list, backend: str = "local", **kw: Any) -> BatchResult:
        self.calls.append({"configs": configs, "backend": backend, **kw})
        out, labels, progress = Path(kw["out"]), kw["labels"], kw.get("progress")
        if progress is not None:
            progress(0, 0, len(labels), self.skipped)
        if self.before is not None:
            self.before(out)
        rows = []
        for i, lab in enumerate(labels):
            failed = self.fails(lab)
            rows.append({"id": f"s{lab['seed']:04d}-{i:03d}", **lab,
                         "status": "failed" if failed else "ok",
                         "error": f"raised RuntimeError: trial {i} failed" if failed else "",
                         "outcome": None if failed else "goal" if self.wins(lab) else "collision",
                         "success": None if failed else self.wins(lab),
                         "collisions": None if failed else int(not self.wins(lab)),
                         "mean_dev_m": None, "max_dev_m": None, "tau_median_rel_err": None,
                         "rtf": None})
        if progress is not None:
            progress(len(rows), sum(r["status"] != "ok" for r in rows), len(rows), self.skipped)
        keys = [k for k in labels[0] if k != "seed"]
        files = [out / "trials.csv", out / "summary.csv"] + [
            out / f"robustness_{k}.png" for k in keys if kw.get("plots", True)]
        self.result = BatchResult(rows, summarize(rows, keys), keys, out,
                                  ran=len(rows) - self.skipped, skipped=self.skipped, files=files)
        return self.result


class _Terminal(io.StringIO):
    """stderr as a terminal: the progress bar redraws itself in place."""

    def isatty(self) -> bool:
        return True


def _batch(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], stand_in: _Batch,
           *argv: str, status: int = 0) -> tuple[str, str]:
    """Run ``loomlab batch ARGV`` with the stand-in; returns stdout and stderr."""
    monkeypatch.setattr(batch, "run_batch", stand_in)
    capsys.readouterr()
    assert main(["batch", *argv]) == status
    captured = capsys.readouterr()
    return captured.out, captured.err


def _threshold_lines(printed: str) -> list[str]:
    table_and_lines, _ = printed.split("\n\n", 1)
    return [ln for ln in table_and_lines.splitlines() if ": success " in ln]


def test_the_90_percent_line_names_the_first_numeric_value_below_it(
        monkeypatch, tmp_path: Path, capsys) -> None:
    """Pixel noise 0, 25, 50 over 10 seeds: 10, 9 and 8 successes (rates 1.0, 0.9, 0.8), the
    same for either perception and entry noise: the first value below 90 % is 50 (0.9 is not
    below). Pins: a line for the numeric key only; text (perception) and true/false
    (entry_noise) keys, and a key given one value (scale, a fixed setting), have none."""
    stand_in = _Batch(wins=lambda lab: lab["seed"] < {0.0: 10, 25.0: 9, 50.0: 8}[
        lab["camera.pixel_std"]])
    out, _ = _batch(monkeypatch, capsys, stand_in, "--seeds", "0:10", "--set",
                    "camera.pixel_std=0,25,50", "--set", "perception=truth,vision", "--set",
                    "entry_noise=true,false", "--set", "scale=0.3", "--out", str(tmp_path / "b"))
    assert _threshold_lines(out) == ["camera.pixel_std: success first below 90 % at 50.0"]


def test_the_90_percent_line_of_an_integer_key_whose_first_value_is_0(
        monkeypatch, tmp_path: Path, capsys) -> None:
    """Latency 0 frames at speed 0.5: 8 of 10 succeed; every other configuration 10 of 10.
    Pins: an integer key gets its line; a first value of 0 is named (it is not 'no value'); each
    swept key's line names the smallest of its values in a configuration below 90 %, in the
    --set order."""
    stand_in = _Batch(wins=lambda lab: (lab["latency_frames"], lab["speed"]) != (0, 0.5)
                      or lab["seed"] < 8)
    out, _ = _batch(monkeypatch, capsys, stand_in, "--seeds", "0:10", "--set",
                    "latency_frames=0,1", "--set", "speed=1,0.5", "--out", str(tmp_path / "b"))
    assert _threshold_lines(out) == ["latency_frames: success first below 90 % at 0",
                                     "speed: success first below 90 % at 0.5"]


def test_the_printed_summary_counts_and_outputs(monkeypatch, tmp_path: Path, capsys) -> None:
    """2 seeds x 2 pixel noise levels, one of them already done and one failed to run. Pins the
    whole of stdout: the table, the 90 % line (the failed trial is out of the rate), the counts
    (run, already done, failed) and every output file, one a line."""
    out = tmp_path / "b"
    stand_in = _Batch(fails=lambda lab: (lab["seed"], lab["camera.pixel_std"]) == (1, 4.0),
                      skipped=1)
    printed, _ = _batch(monkeypatch, capsys, stand_in, "--seeds", "0:2", "--set",
                        "camera.pixel_std=0,4", "--out", str(out))
    assert stand_in.result is not None
    assert printed == (
        stand_in.result.table() + "\n"
        "camera.pixel_std: success at or above 90 % at every swept value\n"
        "\n4 trials (3 run, 1 already done, 1 failed); outputs:\n"
        f"  {out / 'trials.csv'}\n  {out / 'summary.csv'}\n"
        f"  {out / 'robustness_camera.pixel_std.png'}\n")


def test_a_batch_with_some_failed_trials_exits_0(monkeypatch, tmp_path: Path, capsys) -> None:
    """Pins: failed trials are rows of the batch, not its failure, while one trial ran."""
    printed, err = _batch(monkeypatch, capsys, _Batch(fails=lambda lab: lab["seed"] == 0),
                          "--seeds", "0:2", "--out", str(tmp_path / "b"))
    assert "2 trials (2 run, 0 already done, 1 failed); outputs:" in printed
    assert "error" not in err


def _failing(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
             *argv: str) -> tuple[str, str]:
    """Run a batch whose every trial fails: exit 1; returns stdout and the last stderr line
    (the lines before it are the progress bar's)."""
    monkeypatch.setattr(batch, "run_batch", _Batch(fails=lambda lab: True))
    capsys.readouterr()
    with pytest.raises(SystemExit) as info:
        main(["batch", *argv])
    captured = capsys.readouterr()
    *bar, last = captured.err.splitlines()
    assert info.value.code == 1 and all(ln.startswith("loomlab batch [") for ln in bar)
    return captured.out, last


def test_a_batch_in_which_every_trial_failed_names_the_first_and_exits_1(
        monkeypatch, tmp_path: Path, capsys) -> None:
    """Pins: the counts are printed, then one error line naming the first trial (in the
    batch's order) and its own error."""
    printed, line = _failing(monkeypatch, capsys, "--seeds", "4:7", "--out", str(tmp_path / "b"))
    assert "\n3 trials (3 run, 0 already done, 3 failed); outputs:" in printed
    assert line == ("loomlab batch: error: every trial failed; the first (s0004-000): raised "
                    "RuntimeError: trial 0 failed")


def test_a_batch_of_one_trial_that_failed_exits_1(monkeypatch, tmp_path: Path, capsys) -> None:
    printed, line = _failing(monkeypatch, capsys, "--seeds", "3", "--set", "perception=truth",
                             "--out", str(tmp_path / "b"))
    assert "\n1 trial (1 run, 0 already done, 1 failed); outputs:" in printed
    assert line == ("loomlab batch: error: every trial failed; the first (s0003-000): raised "
                    "RuntimeError: trial 0 failed")


def test_the_options_reach_run_batch(monkeypatch, tmp_path: Path, capsys) -> None:
    """Pins: --backend, --workers, --address, --retry-failed, --no-plots and --out are passed
    on; one configuration per seed and value, labelled with them, none rendering video
    frames; the progress bar is the one shown on stderr."""
    out = tmp_path / "b"
    stand_in = _Batch()
    _, err = _batch(monkeypatch, capsys, stand_in, "--seeds", "3:5", "--set",
                    "camera.pixel_std=0,4", "--workers", "3", "--backend", "ray", "--address",
                    "10.0.0.1:6379", "--retry-failed", "--no-plots", "--out", str(out))
    [call] = stand_in.calls
    assert (call["backend"], call["workers"], call["address"]) == ("ray", 3, "10.0.0.1:6379")
    assert (call["retry_failed"], call["plots"], Path(call["out"])) == (True, False, out)
    assert sorted((lab["camera.pixel_std"], lab["seed"]) for lab in call["labels"]) == [
        (0.0, 3), (0.0, 4), (4.0, 3), (4.0, 4)]
    assert all(set(lab) == {"camera.pixel_std", "seed"} for lab in call["labels"])
    assert [(c.pixel_std, c.seed) for c in call["configs"]] == [
        (lab["camera.pixel_std"], lab["seed"]) for lab in call["labels"]]
    assert not any(c.render_frames for c in call["configs"])
    assert "loomlab batch [" in err and "4/4 done, 0 failed" in err


def test_the_defaults_are_ten_seeds_local_all_cores_plots_and_no_retry(
        monkeypatch, tmp_path: Path, capsys) -> None:
    """Pins the documented defaults (``loomlab batch --help``): seeds 0:10, the local backend,
    the machine's cores (no --workers), no Ray address, failed trials kept, plots drawn."""
    stand_in = _Batch()
    _batch(monkeypatch, capsys, stand_in, "--out", str(tmp_path / "b"))
    [call] = stand_in.calls
    assert (call["backend"], call["workers"], call["address"]) == ("local", None, None)
    assert (call["retry_failed"], call["plots"]) == (False, True)
    assert sorted(lab["seed"] for lab in call["labels"]) == list(range(10))


@pytest.mark.parametrize("workers", ["0", "-2"])
def test_fewer_than_one_worker_is_refused_before_any_trial(monkeypatch, tmp_path: Path, capsys,
                                                           workers: str) -> None:
    stand_in = _Batch()
    monkeypatch.setattr(batch, "run_batch", stand_in)
    fail(capsys, ["batch", "--workers", workers, "--out", str(tmp_path / "b")],
         f"--workers must be >= 1, got {workers}")
    assert stand_in.calls == []


def test_an_out_that_is_a_file_is_refused_before_any_trial(monkeypatch, tmp_path: Path,
                                                           capsys) -> None:
    taken = tmp_path / "taken"
    taken.write_text("a file, not a folder")
    stand_in = _Batch()
    monkeypatch.setattr(batch, "run_batch", stand_in)
    fail(capsys, ["batch", "--seeds", "0", "--out", str(taken)], "--out", "not a folder")
    assert stand_in.calls == []


def _interrupt(out: Path) -> None:
    raise KeyboardInterrupt


def _finish_one_then_interrupt(out: Path) -> None:
    folder = out / "trials" / "s0000-000"
    folder.mkdir(parents=True)
    (folder / "result.json").write_text('{"row": {"status": "ok"}}')
    raise KeyboardInterrupt


def _half_write_one_then_interrupt(out: Path) -> None:
    folder = out / "trials" / "s0000-000"
    folder.mkdir(parents=True)
    (folder / ".result.json.99.partial").write_text('{"row": {"sta')
    raise KeyboardInterrupt


@pytest.mark.parametrize("before, kept", [(_interrupt, False), (_finish_one_then_interrupt, True),
                                          (_half_write_one_then_interrupt, False)])
def test_ctrl_c_says_whether_finished_trials_are_kept_and_exits_130(
        monkeypatch, tmp_path: Path, capsys, before, kept: bool) -> None:
    """Pins the one stderr line of a stopped batch: where the finished trials are and how to
    resume when a result.json was written, else that none had finished (a half-written
    file is not a finished trial); nothing on stdout."""
    out = tmp_path / "b"
    printed, err = _batch(monkeypatch, capsys, _Batch(before=before), "--seeds", "0:2",
                          "--out", str(out), status=130)
    assert printed == ""
    assert err == ("loomlab batch: interrupted; " + (
        f"finished trials are kept in {out} (rerun the same command to resume)\n" if kept
        else "no trial had finished\n"))


def test_sigterm_stops_the_batch_as_ctrl_c_does_and_the_handler_is_given_back(
        monkeypatch, tmp_path: Path, capsys) -> None:
    """``kill PID`` during the batch: the same exit 130 and line as Ctrl-C; afterwards SIGTERM
    is handled as before the command (here by the test's own handler)."""

    class Previous(Exception):
        pass

    def previous(signum: int, frame: object) -> None:
        raise Previous

    def kill(out: Path) -> None:
        signal.raise_signal(signal.SIGTERM)

    old = signal.signal(signal.SIGTERM, previous)
    try:
        _, err = _batch(monkeypatch, capsys, _Batch(before=kill), "--seeds", "0",
                        "--out", str(tmp_path / "b"), status=130)
        assert signal.getsignal(signal.SIGTERM) is previous
    finally:
        signal.signal(signal.SIGTERM, old)
    assert err == "loomlab batch: interrupted; no trial had finished\n"


@pytest.mark.parametrize("before", [None, _interrupt])
def test_on_a_terminal_the_progress_bar_line_is_ended(monkeypatch, tmp_path: Path, capsys,
                                                      before) -> None:
    """The bar redraws itself in place (``\\r``, no newline): the command ends its line once
    the batch is over or stopped, so what follows starts on a line of its own."""
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    _batch(monkeypatch, capsys, _Batch(before=before), "--seeds", "0:2",
           "--out", str(tmp_path / "b"), status=0 if before is None else 130)
    text = terminal.getvalue()
    assert text.startswith("\rloomlab batch [")
    assert text.endswith("  \n" if before is None else
                         "  \nloomlab batch: interrupted; no trial had finished\n"), repr(text)
