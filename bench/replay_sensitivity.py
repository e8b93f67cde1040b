"""How much a replay's time-to-transit moves when the frames change by a grey level.

Runs one 2 s vision trial in the corridor at 40 Hz, then replays its raw frames from an MCAP
ROS 2 bag with a fraction of the pixel values (per pixel and channel, seeded) changed by -1 or
+1 grey level, and prints, per fraction, the median relative time-to-transit difference
against the trial's own percepts over the landmarks the images measured in both
(``median_rel_tau_diff_<fraction>``). A JPEG at quality 90 changes nearly every value by a
grey level or two: this is the dose-response behind JPEG's replay difference
(docs/recording.md, "ROS bags").

``--stages``: instead, which of the estimator's discrete choices makes the difference. For each
setting in ``STAGES`` (one gate or stage switched off, or all of them), the same run's frames
as a JPEG bag (quality 90) and as a raw bag are replayed with that setting, and the median
relative time-to-transit difference between the two replays is printed
(``jpeg_median_rel_tau_diff_<setting>``, with ``pairs_<setting>``, the landmark measurements
both made). The raw replay is the reference because with the default settings it gives the
trial's percepts exactly (tests/test_rosbag.py); ``default`` is then the JPEG figure of
docs/recording.md.

``--detect-on-raw``: instead, how much of the JPEG difference is the detector's. The same
run's frames are replayed as raw frames, as JPEG, and as JPEG with every keypoint detection
(FAST, FREAK and the choice of new tracks, ``vision.tracks.Tracker._detect``) run on the raw
frame of the same index, so that only tracking sees the JPEG frames; prints
``jpeg_median_rel_tau_diff_default`` and ``_detect_on_raw`` against the raw replay. (A
diagnostic: it swaps the frame inside the tracker, in this process only.)

``--qualities Q1,Q2,...``: instead, the JPEG difference by JPEG quality. The same run's frames
as JPEG bags at each quality (OpenCV's encoder, 4:2:0 chroma) are replayed, and the median
relative time-to-transit difference against the raw frames' replay is printed
(``jpeg_median_rel_tau_diff_q<Q>``, with ``pairs_q<Q>``): how far from the trial even a
nearly lossless JPEG replays. With it, the raw replay's median relative error against the
exact τ over the landmarks in the controller's window (``raw_tau_err_in_window``): with
``--set``, how accurate the estimator is with those settings.

``--smooth W1,W2,...``: instead, whether the JPEG difference is frame-to-frame jitter that a
filter over time would average away. Each landmark's time-to-transit in the raw frames' replay
and in the JPEG replay (quality 90) is carried to the current frame along ``τ̇ = -1`` and the
median taken over the frames of the last ``W`` seconds (causal, per landmark; ``W = 0`` is the
percept itself); prints the median relative difference of the two smoothed series
(``jpeg_median_rel_tau_diff_w<W>``) and, over the landmarks whose exact τ lies in the
controller's window (``trials.sim.task.TAU_WINDOW_S``), the smoothed raw replay's median relative
error against the exact τ (``raw_tau_err_in_window_w<W>``).

``--noise-floor``: instead, how closely two cameras agree that see the same scene through
different sensor noise. Two trials steered by exact percepts (so that the images cannot change
the path), from the mean entry pose, with perfect odometry, differ only in their seed and so
in the draw of their camera noise (Gaussian, ``pixel_std`` grey levels; seeds 0 and 1, and 2
and 3 for the ranges). Their raw frames are replayed through the vision and compared
(``camera_noise_median_rel_tau_diff``: the estimator's repeatability), and the first trial's
frames as JPEG against its raw frames (``jpeg_median_rel_tau_diff``, the JPEG difference of
this setting). Each also over the landmarks whose exact τ lies in the controller's window
(``*_in_window``), and the first replay's error against the exact τ there
(``tau_err_in_window``).

``--set vision.KEY=VALUE`` (repeatable): every replay of either kind with these estimator
settings, and the reference then the raw frames' replay with them (not the trial's own
percepts), e.g. ``--set vision.tracker.detector.fill_cells_to=0`` for the strongest-first
tracker on the same frames (docs/recording.md).

    .venv/bin/python bench/replay_sensitivity.py [--stages | --detect-on-raw | --qualities Q,...
                                                  | --smooth W,... | --noise-floor]
                                                 [--set vision.KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from rosbag_helpers import (  # noqa: E402
    CAMERA_HZ,
    SECONDS,
    Collector,
    measured,
    simulate,
    tau_differences,
    write_run,
)

from robots.odometry import OdometryNoiseModel  # noqa: E402
from trials.recording.overrides import (  # noqa: E402
    apply_overrides,
    overrides_under,
    parse_overrides,
)
from trials.recording.rosbag_replay import replay_bag  # noqa: E402
from trials.sim.task import TAU_WINDOW_S  # noqa: E402
from trials.sim.trial import Trial, TrialConfig  # noqa: E402
from vision.estimator import EstimatorConfig  # noqa: E402

FRACTIONS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0)

#: ``--stages``: the estimator's discrete choices, each switched off (``vision.*`` settings)
STAGES: dict[str, dict[str, float | bool]] = {
    "default": {},
    "no_forward_backward_check": {"vision.tracker.fb_max_px": 1e3},
    "no_reassociation": {"vision.tracker.lost_frames": 0},
    "no_residual_gate": {"vision.loom.max_residual_px": 1e3},
    "no_tangential_gate": {"vision.loom.max_tangential_ratio": 1e3,
                           "vision.loom.max_tangential_px_s": 1e3},
    "no_min_rate_gate": {"vision.loom.min_rate_px_s": 1e-3},
    "coarse_voting_bins": {"vision.voting.bin_width": 1.0},
    "no_pose_correction": {"vision.correct_pose": False},
    "longer_fit_window": {"vision.loom.fit_window_s": 0.6, "vision.tracker.history": 25},
}
STAGES["all_gates_off"] = {k: v for name in ("no_forward_backward_check", "no_reassociation",
                                             "no_residual_gate", "no_tangential_gate",
                                             "no_min_rate_gate", "coarse_voting_bins")
                           for k, v in STAGES[name].items()}


def taus_of(percepts: list) -> list[dict[str, float]]:
    """Per frame, the time-to-transit of each landmark the images measured."""
    return [{k: v[0] for k, v in measured(p).items()} for p in percepts]


def relative(a: list[dict[str, float]], b: list[dict[str, float]],
             only: list[dict] | None = None) -> list[float]:
    """``|b - a| / |a|`` per frame over the landmarks in both (and, with ``only``, in that
    frame's ``only`` too): ``b`` a replay against ``a``, or against the exact τ."""
    rel = []
    for i, (ta, tb) in enumerate(zip(a, b, strict=True)):
        keys = ta.keys() & tb.keys() if only is None else ta.keys() & tb.keys() & only[i].keys()
        rel += [abs(tb[k] - ta[k]) / abs(ta[k]) for k in keys]
    return rel


def differences(a: list, b: list, only: list[dict] | None = None) -> list[float]:
    """Relative time-to-transit differences of two replays' percepts, over the landmarks
    both measured (and, with ``only``, in that frame's ``only`` too)."""
    return relative(taus_of(a), taus_of(b), only)


def replay(bag: Path, out: Path, overrides: dict) -> list:
    """The percepts of a bag's replay with the estimator ``overrides``."""
    return replay_bag(bag, out, world="bamberger-corridor", overrides=overrides).percepts


def stage_differences(tmp: Path, run: object, base: dict) -> dict[str, float | int]:
    """The ``--stages`` figures (see the module docstring), on top of the ``base`` settings."""
    out: dict[str, float | int] = {}
    raw = write_run("mcap", tmp / "raw", run, "rgb8")
    jpeg = write_run("mcap", tmp / "jpeg", run, "jpeg", quality=90)
    for name, overrides in STAGES.items():
        settings = {**base, **overrides}
        rel = differences(replay(raw, tmp / f"raw_{name}.csv", settings),
                          replay(jpeg, tmp / f"jpeg_{name}.csv", settings))
        out[f"jpeg_median_rel_tau_diff_{name}"] = float(f"{np.median(rel):.3g}")
        out[f"pairs_{name}"] = len(rel)
    return out


@contextlib.contextmanager
def detection_frames(mode: str, raw_frames: list[np.ndarray]) -> Iterator[None]:
    """Within the block, every ``Tracker`` of this process ``"capture"``s its grey frames into
    ``raw_frames`` (in order), or ``"swap"``s each detection's frame for the captured frame of
    the same index (the replays of one run have the same frames in the same order)."""
    from vision.tracks import Tracker

    update, detect = Tracker.update, Tracker._detect
    index = [-1]

    def counted_update(self: Tracker, gray: np.ndarray, *args: object, **kw: object) -> object:
        index[0] += 1
        if mode == "capture":
            raw_frames.append(gray.copy())
        return update(self, gray, *args, **kw)

    def swapped_detect(self: Tracker, gray: np.ndarray, *args: object, **kw: object) -> object:
        if mode == "swap":
            if raw_frames[index[0]].shape != gray.shape:
                raise RuntimeError("--detect-on-raw: the replays' frames do not line up")
            gray = raw_frames[index[0]]
        return detect(self, gray, *args, **kw)

    Tracker.update, Tracker._detect = counted_update, swapped_detect
    try:
        yield
    finally:
        Tracker.update, Tracker._detect = update, detect


def detector_share(tmp: Path, run: object, base: dict) -> dict[str, float | int]:
    """The ``--detect-on-raw`` figures (see the module docstring)."""
    raw = write_run("mcap", tmp / "raw", run, "rgb8")
    jpeg = write_run("mcap", tmp / "jpeg", run, "jpeg", quality=90)
    frames: list[np.ndarray] = []
    with detection_frames("capture", frames):
        reference = replay(raw, tmp / "raw.csv", base)
    out: dict[str, float | int] = {}
    for name, mode in (("default", "off"), ("detect_on_raw", "swap")):
        with detection_frames(mode, frames):
            rel = differences(reference, replay(jpeg, tmp / f"jpeg_{name}.csv", base))
        out[f"jpeg_median_rel_tau_diff_{name}"] = float(f"{np.median(rel):.3g}")
        out[f"pairs_{name}"] = len(rel)
    return out


def quality_differences(tmp: Path, run: object, base: dict, qualities: list[int]
                        ) -> dict[str, float | int]:
    """The ``--qualities`` figures (see the module docstring)."""
    raw = write_run("mcap", tmp / "raw", run, "rgb8")
    reference = replay(raw, tmp / "raw.csv", base)
    out: dict[str, float | int] = {"raw_tau_err_in_window": error_in_window(run, reference)}
    for q in qualities:
        jpeg = write_run("mcap", tmp / f"jpeg{q}", run, "jpeg", quality=q)
        rel = differences(reference, replay(jpeg, tmp / f"jpeg{q}.csv", base))
        out[f"jpeg_median_rel_tau_diff_q{q}"] = float(f"{np.median(rel):.3g}")
        out[f"pairs_q{q}"] = len(rel)
    return out


def smoothed(percepts: list, window_s: float) -> list[dict[str, float]]:
    """Per frame, each measured landmark's time-to-transit as the median over the frames of the
    last ``window_s`` seconds of ``τ_j - (t - t_j)`` (its value carried along ``τ̇ = -1``)."""
    t = np.array([p.t for p in percepts])
    taus = taus_of(percepts)
    out = []
    for i in range(len(percepts)):
        first = int(np.searchsorted(t, t[i] - window_s - 1e-9))
        out.append({k: float(np.median([taus[j][k] - (t[i] - t[j])
                                        for j in range(first, i + 1) if k in taus[j]]))
                    for k in taus[i]})
    return out


def exact_in_window(run: object) -> list[dict[str, float]]:
    """Per frame, the exact time-to-transit of the landmarks whose exact τ lies in the
    controller's window (``trials.sim.task.TAU_WINDOW_S``)."""
    lo, hi = TAU_WINDOW_S
    return [{k: lm.time_to_transit for k, lm in q.landmarks.items()
             if lo < lm.time_to_transit < hi} for q in run.truth]  # type: ignore[attr-defined]


def error_in_window(run: object, percepts: list) -> float:
    """The median relative error of ``percepts``' time-to-transit against the exact τ, over
    the landmarks measured whose exact τ lies in the controller's window."""
    return float(f"{np.median(relative(exact_in_window(run), taus_of(percepts))):.3g}")


def smoothing_differences(tmp: Path, run: object, base: dict, windows: list[float]
                          ) -> dict[str, float | int]:
    """The ``--smooth`` figures (see the module docstring)."""
    raw = replay(write_run("mcap", tmp / "raw", run, "rgb8"), tmp / "raw.csv", base)
    jpeg = replay(write_run("mcap", tmp / "jpeg", run, "jpeg", quality=90), tmp / "jpeg.csv",
                  base)
    exact = exact_in_window(run)
    out: dict[str, float | int] = {}
    for w in windows:
        a = smoothed(raw, w)
        rel, err = relative(a, smoothed(jpeg, w)), relative(exact, a)
        out[f"jpeg_median_rel_tau_diff_w{w:g}"] = float(f"{np.median(rel):.3g}")
        out[f"raw_tau_err_in_window_w{w:g}"] = float(f"{np.median(err):.3g}")
        out[f"pairs_w{w:g}"] = len(rel)
    return out


#: ``--noise-floor``: the seed pairs (each pair one scene, two camera-noise draws)
NOISE_SEEDS = ((0, 1), (2, 3))


def noise_pair(tmp: Path, base: dict, seeds: tuple[int, int]) -> dict[str, float | int]:
    """The ``--noise-floor`` figures of one pair of seeds (see the module docstring)."""
    runs = []
    for seed in seeds:
        collector = Collector()
        result = Trial(TrialConfig(seed=seed, perception="truth", entry_noise=False,
                                   odometry_noise=OdometryNoiseModel.none(), timeout_s=SECONDS,
                                   render_frames=True, camera_hz=CAMERA_HZ),
                       sinks=[collector]).run()
        collector.run.truth = list(result.truth_percepts)
        runs.append(collector.run)
    a, b = runs
    poses = [[(s.x, s.y, s.theta, s.odom_x, s.odom_y, s.odom_theta) for s in r.samples]
             for r in runs]
    if poses[0] != poses[1]:
        raise RuntimeError(f"--noise-floor: seeds {seeds} did not drive the same path")
    if all(np.array_equal(fa.rgb, fb.rgb) for fa, fb in zip(a.frames, b.frames, strict=True)):
        raise RuntimeError(f"--noise-floor: seeds {seeds} rendered the same frames")
    tag = f"{seeds[0]}_{seeds[1]}"
    raw = [replay(write_run("mcap", tmp / f"raw{tag}_{k}", r, "rgb8"), tmp / f"raw{tag}_{k}.csv",
                  base) for k, r in enumerate(runs)]
    jpeg = replay(write_run("mcap", tmp / f"jpeg{tag}", a, "jpeg", quality=90),
                  tmp / f"jpeg{tag}.csv", base)
    window = exact_in_window(a)
    out: dict[str, float | int] = {}
    for name, other in (("camera_noise", raw[1]), ("jpeg", jpeg)):
        for suffix, only in (("", None), ("_in_window", window)):
            rel = differences(raw[0], other, only)
            out[f"{name}_median_rel_tau_diff{suffix}"] = float(f"{np.median(rel):.3g}")
            out[f"{name}_pairs{suffix}"] = len(rel)
    out["tau_err_in_window"] = error_in_window(a, raw[0])
    return out


def noise_floor(tmp: Path, base: dict) -> dict[str, float | int | list]:
    """The ``--noise-floor`` figures: the first pair's, and each figure's range over the
    pairs (``*_range``)."""
    pairs = [noise_pair(tmp, base, seeds) for seeds in NOISE_SEEDS]
    out: dict[str, float | int | list] = dict(pairs[0])
    for key in pairs[0]:
        if "pairs" not in key:
            out[f"{key}_range"] = [min(p[key] for p in pairs), max(p[key] for p in pairs)]
    out["seed_pairs"] = [list(s) for s in NOISE_SEEDS]
    out["pixel_std"] = TrialConfig().pixel_std
    return out


def listed(kind: type, lo: float, hi: float, what: str):
    """An argparse type: a comma-separated list of ``kind`` values in ``[lo, hi]``."""
    def parse(text: str) -> list:
        try:
            values = [kind(v) for v in text.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not a comma-separated list of {kind.__name__}s: {text!r}") from None
        if not values or any(not lo <= v <= hi for v in values):
            raise argparse.ArgumentTypeError(f"{what} lie in {lo:g}..{hi:g}: {text!r}")
        return values
    return parse


#: ``--qualities``: JPEG qualities, each 1..100; ``--smooth``: windows in seconds, 0..60
qualities_arg = listed(int, 1, 100, "JPEG qualities")
windows_arg = listed(float, 0.0, 60.0, "windows (s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--stages", action="store_true",
                        help="the JPEG difference with each discrete stage switched off")
    what.add_argument("--detect-on-raw", action="store_true",
                        help="the JPEG difference with the keypoints detected on the raw frames")
    what.add_argument("--qualities", type=qualities_arg, metavar="Q1,Q2,...",
                      help="the JPEG difference at each of these JPEG qualities")
    what.add_argument("--smooth", type=windows_arg, metavar="W1,W2,...",
                      help="the JPEG difference with each landmark's tau smoothed over W s")
    what.add_argument("--noise-floor", action="store_true",
                      help="two camera-noise draws of one scene against each other")
    parser.add_argument("--set", action="append", default=[], metavar="vision.KEY=VALUE",
                        help="estimator settings for every replay (repeatable)")
    args = parser.parse_args()
    try:
        base = parse_overrides(args.set)
        # applied once here so that an unknown field or a refused value is one line, not a
        # traceback from inside the first replay
        apply_overrides(EstimatorConfig(), overrides_under(base, "vision"), "vision")
    except ValueError as exc:
        parser.error(str(exc))
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    # every replay says that the bag has no mount and the default is taken; other warnings
    # (a fit window longer than the tracker's history, say) are shown
    logging.getLogger("trials.recording.rosbag_replay").setLevel(logging.ERROR)
    out: dict[str, float | int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        if args.noise_floor:
            print(json.dumps(noise_floor(Path(tmp), base)))
            return
        run, _ = simulate(Path(tmp) / "trial_bag")
        if args.stages:
            print(json.dumps(stage_differences(Path(tmp), run, base)))
            return
        if args.detect_on_raw:
            print(json.dumps(detector_share(Path(tmp), run, base)))
            return
        if args.qualities:
            print(json.dumps(quality_differences(Path(tmp), run, base, args.qualities)))
            return
        if args.smooth:
            print(json.dumps(smoothing_differences(Path(tmp), run, base, args.smooth)))
            return
        reference = None
        if base:  # the raw frames' replay with the same settings
            raw = write_run("mcap", Path(tmp) / "raw", run, "rgb8")
            reference = replay(raw, Path(tmp) / "raw.csv", base)
        for frac in FRACTIONS:
            rng = np.random.default_rng(1)

            def perturb(rgb: np.ndarray, frac: float = frac,
                        rng: np.random.Generator = rng) -> np.ndarray:
                changed = rng.random(rgb.shape) < frac
                step = rng.integers(0, 2, rgb.shape) * 2 - 1
                return np.clip(rgb.astype(int) + changed * step, 0, 255).astype(np.uint8)

            bag = write_run("mcap", Path(tmp) / f"p{frac:g}", run, "rgb8",
                            frames_through=perturb)
            percepts = replay(bag, Path(tmp) / f"p{frac:g}.csv", base)
            if reference is None:
                rel, n_trial, _ = tau_differences(run, percepts)
            else:
                rel = differences(reference, percepts)
                n_trial = sum(len(measured(p)) for p in reference)
            out[f"median_rel_tau_diff_{frac:g}"] = float(f"{np.median(rel):.3g}")
            out[f"measured_both_{frac:g}"] = len(rel)
        out["measured_trial"] = n_trial
    print(json.dumps(out))


if __name__ == "__main__":
    main()
