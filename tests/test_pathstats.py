"""pathstats on constructed data with known answers: ellipses of straight lines with Gaussian
offsets, the smoothing's effect on a noisy arc, classes of hand-built pairs, groups with a known
difference in mean y, pairs with a built-in correlation, the emergence tests and the CSV
format's errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from pathstats.emergence import ks_poisson, poisson_probabilities, sampled_rate, window_counts
from pathstats.pairs import (
    Pair,
    classify,
    correlate,
    find_pairs,
    pair_correlations,
    window_correlation,
)
from pathstats.paths import Path2D, mean_path, process, process_all, smooth
from pathstats.report import analyse, left_out_text
from pathstats.tracks import Track, TrackError, read_tracks, write_tracks

RATE = 131.5


def line(tid: str, t0: float, start, direction_deg: float = 0.0, speed: float = 10.17,
         duration: float = 1.6) -> Track:
    t = t0 + np.arange(0.0, duration, 1.0 / RATE)
    d = np.array([math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg))])
    return Track(tid, t, np.asarray(start, float) + speed * (t - t0)[:, None] * d)


def test_ellipses_of_straight_lines_with_gaussian_offsets():
    rng = np.random.default_rng(1)
    sigma, mu, n = 0.1, 1.5, 1000
    offsets = rng.normal(mu, sigma, n)
    paths = process_all([line(str(i), 0.0, (-1.0, y), duration=1.35)
                         for i, y in enumerate(offsets)])
    mp = mean_path(paths)
    ok = mp.has_ellipses
    assert ok.sum() == 121  # 0 to 12 m every 0.1 m
    np.testing.assert_allclose(mp.axes[ok, 0], sigma, rtol=0.05)
    np.testing.assert_allclose(mp.axes[ok, 0], np.std(offsets, ddof=1), rtol=1e-6)
    assert np.all(mp.axes[ok, 1] < 1e-6)  # no spread along the lines
    np.testing.assert_allclose(np.abs(mp.vectors[ok, 1, 0]), 1.0, atol=1e-9)  # major axis = y
    np.testing.assert_allclose(mp.mean[ok, 1], mu, atol=0.01)
    np.testing.assert_allclose(mp.mean[ok, 0], mp.s[ok], atol=0.01)


def test_ellipses_follow_the_direction_of_oblique_lines():
    # Lines at 30 degrees crossing x = 0 at y0 ~ N(0, sigma): arc length counts from x = 0, so
    # the points at one arc length differ only by y0, along y, not across the lines.
    rng = np.random.default_rng(2)
    sigma, angle = 0.3, 30.0
    y0 = rng.normal(0.0, sigma, 500)
    rise = math.tan(math.radians(angle))
    paths = process_all([line(str(i), 0.0, (-1.0, y - rise), angle)
                         for i, y in enumerate(y0)], x_range=(0.0, 8.0))
    mp = mean_path(paths)
    ok = mp.has_ellipses
    assert ok.sum() == int(8.0 / math.cos(math.radians(angle)) / 0.1) + 1
    np.testing.assert_allclose(mp.axes[ok, 0], sigma, rtol=0.05)
    np.testing.assert_allclose(np.abs(mp.vectors[ok, 1, 0]), 1.0, atol=1e-9)
    direction = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
    np.testing.assert_allclose(mp.mean[ok], np.outer(mp.s[ok], direction) + [0, y0.mean()],
                               atol=0.01)


def test_fewer_than_20_tracks_skip_the_ellipses_with_a_message():
    paths = process_all([line(str(i), 0.0, (-1.0, 0.1 * i)) for i in range(19)])
    mp = mean_path(paths)
    assert not mp.has_ellipses.any() and np.all(np.isnan(mp.axes))
    assert "need 20" in mp.message and "19" in mp.message
    assert np.all(np.isfinite(mp.mean))


def test_smoothing_removes_jitter_and_keeps_the_arc():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 1.5, 1.0 / RATE)
    radius, v = 8.0, 10.17
    truth = np.column_stack([radius * np.sin(v * t / radius),
                             radius * (1 - np.cos(v * t / radius))])
    noisy = truth + rng.normal(0.0, 0.03, truth.shape)
    tr = Track("arc", t, noisy)
    err_raw = np.sqrt(np.mean(np.sum((noisy - truth) ** 2, axis=1)))
    err_smooth = np.sqrt(np.mean(np.sum((smooth(tr) - truth) ** 2, axis=1)))
    assert err_smooth < 0.75 * err_raw
    # the same F with t in seconds (one "frame" per second) bends the arc away: the unit matters
    err_seconds = np.sqrt(np.mean(np.sum((smooth(tr, rate_hz=1.0) - truth) ** 2, axis=1)))
    assert err_seconds > 3 * err_raw
    np.testing.assert_allclose(smooth(tr, f=1.0), noisy, atol=1e-9)  # F = 1 interpolates


def test_twenty_tracks_are_enough_for_the_ellipses():
    """At least 20 paths per step give an ellipse: 20 horizontal lines at y = 0.1 i
    (i = 0..19) have one at every step, major semi-axis the sample standard deviation of
    0.1 i, 0.1 sqrt(20 · 21 / 12) = 0.1 sqrt(35) m, along y."""
    mp = mean_path(process_all([line(str(i), 0.0, (-1.0, 0.1 * i)) for i in range(20)]))
    assert mp.has_ellipses.all() and len(mp.s) == 121 and mp.message == ""
    np.testing.assert_allclose(mp.axes[:, 0], 0.1 * math.sqrt(35.0), rtol=1e-6)
    np.testing.assert_allclose(mp.axes[:, 1], 0.0, atol=1e-6)


def test_the_smoothing_is_a_low_pass_of_the_papers_cut_off():
    """csaps' F = 0.85 is scipy's λ = (1 - F) / F = 0.176 with t in frames; a smoothing spline
    then passes a sinusoid of ω rad/frame with gain about 1 / (1 + λ ω⁴), a low-pass of
    cut-off λ^(-1/4) = 1.54 rad/frame (32 Hz at 131.5 Hz): 10 Hz kept, 60 Hz mostly gone."""
    t = np.arange(0.0, 3.0, 1.0 / RATE)
    lam = (1 - 0.85) / 0.85
    for hz in (10.0, 20.0, 31.0, 45.0, 60.0):
        y = 0.1 * np.sin(2 * np.pi * hz * t)
        out = smooth(Track("s", t, np.column_stack([10.17 * t, y])))[:, 1]
        gain = np.std(out[100:-100]) / np.std(y[100:-100])  # away from the ends
        omega = 2 * np.pi * hz / RATE
        assert gain == pytest.approx(1 / (1 + lam * omega ** 4), abs=0.04), hz


def test_hand_built_pairs_get_every_class():
    tracks = [
        line("single", 0.0, (-1.0, 1.0)),          # alone: C1
        line("lead", 10.0, (-1.0, 1.0)),           # leads 'mid': C2
        line("mid", 10.6, (-1.0, 1.5)),            # follows 'lead', leads 'last': C3
        line("last", 11.2, (-1.0, 2.0)),           # follows 'mid': C4 ('lead' is > 10 m away)
        line("far", 20.0, (-1.0, 1.0)),            # 0.1 s later than 'brief' ends: no pair
        line("brief", 19.0, (-1.0, 1.0), duration=1.1),
    ]
    paths = process_all(tracks, x_range=(-1.0, 30.0))
    pairs = find_pairs(paths)
    assert {(p.leader, p.follower) for p in pairs} == {("lead", "mid"), ("mid", "last")}
    cls = classify([p.id for p in paths], pairs)
    assert cls == {"single": "C1", "lead": "C2", "mid": "C3", "last": "C4", "far": "C1",
                   "brief": "C1"}
    # initial distance: 0.4 s at 10.17 m/s along x and 0.5 m across
    assert pairs[0].initial_distance_m == pytest.approx(math.hypot(0.6 * 10.17, 0.5), abs=1e-3)


def test_frames_and_distance_thresholds():
    # overlap of exactly 20 frames is not enough (more than 20 is required)
    a = Track("a", np.arange(40) / RATE, np.column_stack([np.arange(40) * 0.08, np.zeros(40)]))
    b = Track("b", (np.arange(40) + 20) / RATE,
              np.column_stack([np.arange(40) * 0.08, np.ones(40)]))
    c = Track("c", (np.arange(40) + 19) / RATE,
              np.column_stack([np.arange(40) * 0.08, np.ones(40)]))
    far = Track("far", (np.arange(40) + 5) / RATE,
                np.column_stack([np.arange(40) * 0.08, np.full(40, 11.5)]))
    paths = process_all([a, b], x_range=(0.0, 10.0))
    assert find_pairs(paths) == []
    paths = process_all([a, c, far], x_range=(0.0, 10.0))
    assert [(p.leader, p.follower, p.frames) for p in find_pairs(paths)] == [("a", "c", 21)]


def _stub(pid, t, xy=None, *, mean_y=0.0, length_m=12.0, complete=True):
    """A Path2D built by hand (no smoothing): ``xy`` the positions at times ``t``."""
    t = np.atleast_1d(np.asarray(t, float))
    xy = np.zeros((len(t), 2)) if xy is None else np.asarray(xy, float)
    return Path2D(pid, float(t[0]), t, xy, xy, length_m, mean_y, complete)


def test_a_pair_must_be_closer_than_10_m_not_at_10_m():
    """Side by side on parallel lines, 10 m apart exactly: never closer than 10 m, so no pair;
    9.99 m apart: a pair over all 59 shared frames."""
    t = np.arange(60) / RATE
    lead = _stub("a", t, np.column_stack([10.0 * t, np.zeros(60)]))
    for dy, want in ((10.0, []), (9.99, [("a", "b", 59)])):
        fol = _stub("b", t[1:], np.column_stack([10.0 * t[1:], np.full(59, dy)]))
        assert [(p.leader, p.follower, p.frames) for p in find_pairs([fol, lead])] == want


def test_the_initial_distance_is_at_the_first_shared_frame():
    """A leader along y = 0 from x = -1 and a follower 0.3 s later from (-1, 4) heading 20°
    toward it: at t = 0.3 s the leader is at x = -1 + 0.3 · 10.17, so the initial distance is
    hypot(3.051, 4) = 5.031 m (they are 3.9 m apart when the leader's track ends)."""
    paths = process_all([line("lead", 0.0, (-1.0, 0.0)), line("fol", 0.3, (-1.0, 4.0), -20.0)],
                        x_range=(-1.0, 30.0))
    [pair] = find_pairs(paths)
    assert (pair.leader, pair.follower) == ("lead", "fol")
    assert pair.initial_distance_m == pytest.approx(math.hypot(0.3 * 10.17, 4.0), abs=1e-6)


def test_groups_with_a_known_difference_in_mean_y():
    tracks, k = [], 0
    for i in range(30):  # singles at y = 1, 10 s apart
        tracks.append(line(f"s{i}", 10.0 * i, (-1.0, 1.0)))
    for i in range(30):  # pairs: leader at y = 1, follower 0.3 s later at y = 1.7
        t0 = 400.0 + 10.0 * i
        tracks.append(line(f"l{i}", t0, (-1.0, 1.0)))
        tracks.append(line(f"f{i}", t0 + 0.3, (-1.0, 1.7)))
        k += 1
    an = analyse(tracks)
    g = an.group_summary()
    assert g["G1"]["n"] == 60 and g["G2"]["n"] == 30
    assert g["G2_minus_G1_mean_y_m"] == pytest.approx(0.7, abs=1e-6)
    assert an.groups["G2"].mean[an.groups["G2"].has_ellipses, 1] == pytest.approx(1.7, abs=1e-6)


def test_pairs_with_a_built_in_correlation():
    rng = np.random.default_rng(4)
    tracks, dy_true, d_true = [], [], []
    for i in range(40):
        gap = rng.uniform(0.1, 0.8)  # s between leader and follower
        dy = 0.8 - 0.6 * gap + rng.normal(0, 0.1)
        t0 = 10.0 * i
        tracks.append(line(f"l{i}", t0, (-1.0, 1.0)))
        tracks.append(line(f"f{i}", t0 + gap, (-1.0, 1.0 + dy)))
        dy_true.append(dy)
        d_true.append(math.hypot(gap * 10.17, dy))
    an = analyse(tracks)
    c = an.correlations["mean_y"]
    assert c.r == pytest.approx(np.corrcoef(d_true, dy_true)[0, 1], abs=1e-6)
    assert c.r < -0.5


def test_route_length_correlation_from_bumped_paths():
    # follower paths bulge sideways by an amount that shrinks with the gap: longer routes
    rng = np.random.default_rng(5)
    tracks, d_true, dl_true = [], [], []
    for i in range(30):
        gap = rng.uniform(0.1, 0.9)
        amp = 1.5 * (1.0 - gap)
        t0 = 10.0 * i
        tracks.append(line(f"l{i}", t0, (-1.0, 1.0)))
        t = t0 + gap + np.arange(0.0, 1.6, 1.0 / RATE)
        x = -1.0 + 10.17 * (t - t[0])
        y = 1.0 + amp * np.sin(np.pi * np.clip(x, 0, 12) / 12.0)
        tracks.append(Track(f"f{i}", t, np.column_stack([x, y])))
        xs = np.linspace(0, 12, 20001)
        ys = 1.0 + amp * np.sin(np.pi * xs / 12.0)
        dl_true.append(np.sum(np.hypot(np.diff(xs), np.diff(ys))) - 12.0)
        d_true.append(math.hypot(gap * 10.17, 0.0))
    an = analyse(tracks)
    c = an.correlations["route"]
    dl = [an_path.length_m for an_path in an.paths if an_path.id.startswith("f")]
    np.testing.assert_allclose(np.array(dl) - 12.0, dl_true, atol=0.01)
    assert c.r == pytest.approx(np.corrcoef(d_true, dl_true)[0, 1], abs=0.02)
    assert c.r < -0.9


def test_window_correlation_of_crowded_windows():
    # the more vehicles in a 40 s window, the higher they fly: R close to +1 by construction
    rng = np.random.default_rng(6)
    tracks, t = [], 0.0
    for w in range(8):
        n = 2 + 3 * w
        for k in range(n):
            tracks.append(line(f"w{w}k{k}", 40.0 * w + 39.0 * k / n, (-1.0, 0.5 + 0.1 * n)))
    an = analyse(tracks)
    c = an.correlations["window"]
    assert c.r > 0.9 and c.slope == pytest.approx(0.1, rel=0.2)
    del rng, t


def test_window_correlation_of_hand_counted_windows():
    """Windows of 2 s stepping 1 s from the first emergence (0 s), [start, start + 2): the
    emergences 0, 1, 2, 3 and 9 s (mean y equal to the time) fall as [0, 2): 0, 1; [1, 3): 1, 2;
    [2, 4): 2, 3; [3, 5): 3; [4, 6): none; ... [8, 10): 9, the last window (it starts no later
    than 9 - 2 + 1 s). The empty windows are not points."""
    paths = [_stub(f"p{e}", float(e), mean_y=float(e)) for e in (0, 1, 2, 3, 9)]
    c = window_correlation(paths, window_s=2.0, window_step_s=1.0)
    np.testing.assert_array_equal(c.x, [2, 2, 2, 1, 1])
    np.testing.assert_allclose(c.y, [0.5, 1.5, 2.5, 3.0, 9.0])
    assert c.r == pytest.approx(stats.pearsonr(c.x, c.y).statistic)


def test_pair_correlations_use_follower_minus_leader_and_complete_pairs_for_routes():
    """Four pairs with initial distances 1-4 m; each follower flies 0.1 m per metre of
    distance further toward +y than its leader; the follower of the pair at 4 m stops before
    x = 12 m (its route 5 m shorter), so the route correlation has the other three pairs only:
    followers longer by 3, 2, 1 m, R = -1."""
    paths, pairs = [], []
    for d, extra in ((1.0, 3.0), (2.0, 2.0), (3.0, 1.0), (4.0, -5.0)):
        paths += [_stub(f"l{d:g}", 0.0, mean_y=1.0, length_m=12.0),
                  _stub(f"f{d:g}", 0.1, mean_y=1.0 + 0.1 * d, length_m=12.0 + extra,
                        complete=d < 4)]
        pairs.append(Pair(f"l{d:g}", f"f{d:g}", 30, d))
    c_mean, c_route = pair_correlations(paths, pairs)
    np.testing.assert_allclose(c_mean.x, [1, 2, 3, 4])
    np.testing.assert_allclose(c_mean.y, [0.1, 0.2, 0.3, 0.4])
    assert c_mean.r == pytest.approx(1.0) and c_mean.slope == pytest.approx(0.1)
    np.testing.assert_allclose(c_route.x, [1, 2, 3])
    np.testing.assert_allclose(c_route.y, [3, 2, 1])
    assert c_route.r == pytest.approx(-1.0) and c_route.slope == pytest.approx(-1.0)


def test_a_correlation_needs_three_points():
    assert correlate("two", [1.0, 2.0], [1.0, 3.0]).r is None
    three = correlate("three", [1.0, 2.0, 3.0], [1.0, 3.0, 2.0])
    assert three.r == pytest.approx(0.5) and three.to_dict()["n"] == 3


def test_poisson_probabilities_against_scipy():
    p = poisson_probabilities(0.961)
    assert p["P0"] == pytest.approx(stats.poisson.pmf(0, 0.961))
    assert p["P1"] == pytest.approx(stats.poisson.pmf(1, 0.961))
    assert p["P2+"] == pytest.approx(stats.poisson.sf(1, 0.961))
    assert (round(p["P0"], 4), round(p["P1"], 4), round(p["P2+"], 4)) == (0.3825, 0.3676, 0.2499)


def test_ks_rejects_regular_emergences_and_accepts_poisson():
    regular = np.arange(0.5, 200.0, 1.0 / 0.961)
    assert ks_poisson(regular, (0.0, 200.0), 0.961)["p_gaps"] < 1e-6
    # a burst: uniform gaps but all in the first half of the window
    burst = np.cumsum(np.random.default_rng(8).exponential(0.5 / 0.961, 192))
    assert ks_poisson(burst[burst < 200], (0.0, 200.0), 0.961)["p"] < 1e-6
    rng = np.random.default_rng(7)
    times = np.cumsum(rng.exponential(1 / 0.961, 400))
    assert ks_poisson(times[times <= 200], (0.0, 200.0), 0.961)["p"] > 0.05
    counts = window_counts(regular, (0.0, 200.0))
    assert counts["bins"] == 200 and counts["probabilities"]["P2+"] == 0.0
    starts, theta = sampled_rate(times, 120.0, 10.0, span=(0.0, 200.0))
    assert len(starts) == 21 and np.all(np.abs(theta - 0.961) < 0.3)
    with pytest.raises(ValueError, match="empty"):
        window_counts(times, (5.0, 5.0))


def test_window_counts_and_standard_errors_of_a_hand_counted_window():
    """[0, 4.5] s in 1 s bins is 4 whole bins (the last half second is no bin) and only times
    in [0, 4) s count: [0, 1) holds 0.2, 0.5 (2); [1, 2) none; [2, 3) 2.5 (1); [3, 4) 3.1, 3.9,
    3.95 (3); 4.0 is in the dropped half second. So P(0) = P(1) = 1/4 and P(>= 2) = 2/4, each
    with the standard error of a proportion over 4 bins, sqrt(p (1 - p) / 4): sqrt(3/64) and
    1/4."""
    w = window_counts([0.2, 0.5, 2.5, 3.1, 3.9, 3.95, 4.0, 4.2, -1.0, 7.0], (0.0, 4.5))
    assert w["bins"] == 4
    assert w["probabilities"] == pytest.approx({"P0": 0.25, "P1": 0.25, "P2+": 0.5})
    assert w["standard_errors"] == pytest.approx({"P0": math.sqrt(3 / 64),
                                                  "P1": math.sqrt(3 / 64), "P2+": 0.25})


def test_window_counts_bins_are_half_open_but_the_window_end_counts():
    """Bins are [k, k + 1): a time on an inner edge counts in the bin it starts. A time on the
    window's end counts in the last bin when that bin ends the window ([0, 3]: 3.0 is in
    [2, 3]) and in no bin when a partial bin follows ([0, 3.5]: 3.0 is in the dropped
    [3, 3.5]). Over [10, 13] the edges are 10, 11, 12, 13."""
    assert window_counts([1.0, 1.0, 2.0], (0.0, 3.0))["probabilities"] \
        == pytest.approx({"P0": 1 / 3, "P1": 1 / 3, "P2+": 1 / 3})
    assert window_counts([0.5, 1.5, 3.0, 3.0], (0.0, 3.0))["probabilities"] \
        == pytest.approx({"P0": 0.0, "P1": 2 / 3, "P2+": 1 / 3})
    assert window_counts([0.5, 1.5, 3.0, 3.0], (0.0, 3.5))["probabilities"] \
        == pytest.approx({"P0": 1 / 3, "P1": 2 / 3, "P2+": 0.0})
    assert window_counts([10.0, 11.0, 13.0, 9.99], (10.0, 13.0))["probabilities"] \
        == pytest.approx({"P0": 0.0, "P1": 1.0, "P2+": 0.0})


def test_ks_poisson_of_a_window_not_starting_at_zero_against_scipy():
    """Window [100, 110] s: 99 and 111 s are outside it and not tested. The uniform test is
    scipy's of (t - 100) / 10 against U(0, 1); the gap test is of the gaps counted from the
    window's start (0.5, 1.5, 2, 3, 1.5 s) against the exponential of mean 1 / rate; the rate
    estimated without one is n / T = 5 / 10 s."""
    times = [99.0, 100.5, 102.0, 104.0, 107.0, 108.5, 111.0]
    inside = np.array([100.5, 102.0, 104.0, 107.0, 108.5])
    uniform = stats.kstest((inside - 100.0) / 10.0, "uniform")
    gaps = stats.kstest([0.5, 1.5, 2.0, 3.0, 1.5], stats.expon(scale=1 / 0.3).cdf)
    ks = ks_poisson(times, (100.0, 110.0), rate=0.3)
    assert ks["n"] == 5 and ks["rate"] == 0.3 and ks["estimated_rate"] is False
    assert ks["statistic"] == pytest.approx(uniform.statistic, rel=1e-12)
    assert ks["p"] == pytest.approx(uniform.pvalue, rel=1e-9)
    assert ks["p_gaps"] == pytest.approx(gaps.pvalue, rel=1e-9)
    est = ks_poisson(times, (100.0, 110.0))
    assert est["rate"] == pytest.approx(0.5) and est["estimated_rate"] is True
    assert est["p_gaps"] == pytest.approx(
        stats.kstest([0.5, 1.5, 2.0, 3.0, 1.5], stats.expon(scale=2.0).cdf).pvalue, rel=1e-9)


def test_sampled_rate_counts_both_ends_of_each_window():
    """θ̄(t) = #times in [t, t + 2 s] / 2 s, for t every 1 s from the first time to the last
    minus the window (0 to 3 s): [0, 2] holds 0, 1, 2; [1, 3] 1, 2, 3; [2, 4] 2, 3; [3, 5]
    3, 5."""
    starts, theta = sampled_rate([3.0, 0.0, 5.0, 1.0, 2.0], 2.0, 1.0)
    np.testing.assert_allclose(starts, [0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(theta, [1.5, 1.5, 1.0, 1.0])


def test_csv_round_trip(tmp_path):
    tracks = [line("a", 0.0, (0.0, 1.0)), line("b", 0.5, (0.0, 2.0))]
    path = write_tracks(tmp_path / "p.csv", tracks)
    back = read_tracks(path)
    assert [t.id for t in back] == ["a", "b"]
    np.testing.assert_allclose(back[1].xy, tracks[1].xy, atol=1e-6)
    assert not list(tmp_path.glob("*.partial"))


@pytest.mark.parametrize(("text", "match"), [
    ("id,t,x\na,0,1\n", r"row 1: missing column\(s\) y"),
    ("id,t,x,y\na,0,1,2\na,0.1,nan,2\n", r"row 3: field 'x' is nan"),
    ("id,t,x,y\na,0,1,2\nb,0,1,2\na,0,1,2\n", r"row 4: field 't' = 0 of id 'a' is not after row 2"),
    ("id,t,x,y\na,zero,1,2\n", r"row 2: field 't' is not a number"),
    ("id,t,x,y\n", r"no data rows"),
    # stats drew these into matplotlib errors ("'box_aspect' and 'fig_aspect' must be positive")
    ("id,t,x,y\na,0,1e308,2\na,1,1,2\n", r"row 2: field 'x' is 1e308 \(must be within ±100000 m\)"),
    ("id,t,x,y\na,0,1,2\na,1,1,-1e200\n", r"row 3: field 'y' is -1e200"),
    ("id,t,x,y,t\na,0,1,2,5\n", r"row 1: column\(s\) t given twice"),
])
def test_bad_csv_names_file_row_and_field(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(TrackError, match=match) as err:
        read_tracks(path)
    assert str(path) in str(err.value)


def test_a_track_that_never_enters_the_range_is_dropped():
    assert process(line("x", 0.0, (-20.0, 0.0), duration=0.5)) is None


def test_written_files_get_the_usual_permissions(tmp_path):
    import os

    mask = os.umask(0o022)
    try:
        path = write_tracks(tmp_path / "p.csv", [line("a", 0.0, (0.0, 1.0))])
    finally:
        os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o644


def _lines_and_late_starters() -> tuple[list[Track], np.ndarray, float]:
    """22 lines y = 0.1 x + b_i from x = -1 (b_i = 0.10 ... 0.31 m) and 8 identical lines
    y = 0.1 x that start at x = 6 m (tracks first seen inside the analysed range)."""
    angle = math.degrees(math.atan(0.1))
    b = 0.1 + 0.01 * np.arange(22)
    tracks = [line(f"l{i}", 3.0 * i, (-1.0, -0.1 + bi), angle) for i, bi in enumerate(b)]
    tracks += [line(f"late{j}", 100.0 + 3.0 * j, (6.0, 0.6), angle, duration=0.8)
               for j in range(8)]
    return tracks, b, angle


def test_tracks_that_start_past_x_min_are_left_out_of_the_mean_path():
    """Arc length counts from x = 0; a track first seen at x = 6 m never crosses x = 0, and
    counting its arc from its first point put x = 6 at step 0 (mean path there (1.60, 0.31),
    major semi-axis 2.7 m). It is left out and counted, as one that never reaches x = 0 is."""
    tracks, b, angle = _lines_and_late_starters()
    an = analyse(tracks)
    assert [p.id for p in an.paths] == [f"l{i}" for i in range(22)]
    assert an.left_out == {"start_past_x_min": [f"late{j}" for j in range(8)],
                           "never_reach_x_min": []}
    assert an.to_dict()["left_out"] == {"start_past_x_min": 8, "never_reach_x_min": 0}
    # by hand from the 22 lines: the point at arc length s from x = 0 of line i is
    # (s cos a, b_i + s sin a), so the mean is (s cos a, mean(b) + s sin a) and the points of
    # one step differ only by b_i, along y: major semi-axis std(b), minor 0
    mp = an.mean
    ok = mp.has_ellipses
    assert ok.sum() == 121 and np.all(mp.count[ok] == 22)
    a = math.radians(angle)
    s = mp.s[ok]
    np.testing.assert_allclose(mp.mean[ok, 0], s * math.cos(a), atol=1e-6)
    np.testing.assert_allclose(mp.mean[ok, 1], b.mean() + s * math.sin(a), atol=1e-6)
    np.testing.assert_allclose(mp.mean[0], [0.0, b.mean()], atol=1e-6)  # (0, 0.205)
    np.testing.assert_allclose(mp.axes[ok, 0], np.std(b, ddof=1), rtol=1e-6)  # 0.0649 m
    assert np.all(mp.axes[ok, 1] < 1e-6)
    assert process(tracks[-1]) is None  # one late starter alone
    assert process(tracks[0]) is not None


def test_a_track_first_seen_one_sample_past_x_min_still_counts_from_its_start():
    # a simulated vehicle's first sample is one tick after it emerged on x = 0
    t = np.arange(0.0, 1.4, 1.0 / RATE)
    first = Track("tick", t, np.column_stack([0.07 + 10.17 * t, np.full(len(t), 1.0)]))
    p = process(first)
    assert p is not None and p.points[0, 0] == pytest.approx(0.07, abs=1e-6)
    beyond = Track("late", t, np.column_stack([0.2 + 10.17 * t, np.full(len(t), 1.0)]))
    assert process(beyond) is None  # 0.2 m past, more than 1.5 times its 0.077 m first step


def test_a_path_first_seen_just_past_a_nonzero_x_min_counts_from_its_start():
    """x range [2, 12] m: first seen 0.05 m past x = 2 m (less than 1.5 first steps of
    0.077 m) the path counts from its first point; 0.3 m past it is left out; one from x = 1 m
    is cut where it crosses x = 2 m."""
    t = np.arange(0.0, 1.4, 1.0 / RATE)
    def at(x0):
        return Track(f"x{x0:g}", t, np.column_stack([x0 + 10.17 * t, np.full(len(t), 1.0)]))
    p = process(at(2.05), x_range=(2.0, 12.0))
    assert p is not None and p.points[0, 0] == pytest.approx(2.05, abs=1e-6)
    assert process(at(2.3), x_range=(2.0, 12.0)) is None
    p = process(at(1.0), x_range=(2.0, 12.0))
    np.testing.assert_allclose(p.points[0], [2.0, 1.0], atol=1e-6)
    assert p.length_m == pytest.approx(10.0, abs=1e-6)


def test_a_path_stopping_before_x_max_is_incomplete_and_out_of_the_route_means():
    """A line from x = -1 m that ends 0.8 s later (at x = 7.1 m) is kept, 7.1 m long, but it
    does not span [0, 12] m: it is not complete and its group's mean route is the other
    path's, 12 m."""
    an = analyse([line("full", 0.0, (-1.0, 1.0)), line("short", 10.0, (-1.0, 1.0),
                                                          duration=0.8)])
    by_id = {p.id: p for p in an.paths}
    assert by_id["full"].complete and not by_id["short"].complete
    assert by_id["full"].length_m == pytest.approx(12.0, abs=1e-6)
    last = -1.0 + 10.17 * (np.arange(0.0, 0.8, 1.0 / RATE)[-1])
    assert by_id["short"].length_m == pytest.approx(last, abs=1e-6)
    g1 = an.group_summary()["G1"]
    assert g1["n"] == 2 and g1["route_m"] == pytest.approx(12.0, abs=1e-6)


def test_mean_y_is_over_equal_steps_of_arc_length_not_of_time():
    """A track on the line y = 0.1 x that slows from 25 m/s at x = -1 m to 1 m/s at x = 12 m
    (x = -1 + 25 t - 12 t²) spends most of its samples near x = 12; its mean y is that of the
    arc-length samples s_k = 0.1 k m from x = 0, 0.1 mean(s_k cos a) with tan a = 0.1, as
    for any speed."""
    t = np.arange(0.0, 1.02, 1.0 / RATE)
    x = -1.0 + 25.0 * t - 12.0 * t ** 2
    p = process(Track("slowing", t, np.column_stack([x, 0.1 * x])))
    a = math.atan(0.1)
    s = 0.1 * np.arange(int(12.0 / math.cos(a) / 0.1) + 1)
    assert len(p.points) == len(s)
    assert p.mean_y == pytest.approx(0.1 * np.mean(s * math.cos(a)), abs=1e-6)


def test_the_left_out_wording_agrees_with_the_counts():
    assert left_out_text({"start_past_x_min": 0, "never_reach_x_min": 0}, 0.0) == ""
    assert left_out_text({"start_past_x_min": 1, "never_reach_x_min": 0}, 0.0) == (
        "1 starts past x = 0 m and is left out")
    assert left_out_text({"start_past_x_min": 0, "never_reach_x_min": 3}, 2.5) == (
        "3 never reach x = 2.5 m and are left out")
    assert left_out_text({"start_past_x_min": 1, "never_reach_x_min": 1}, 0.0) == (
        "1 starts past x = 0 m and 1 never reaches x = 0 m and are left out")
