"""Steering laws: Theorem 2, the pursuit baselines and their manifolds, u_c and u_d."""

from __future__ import annotations

import math

import numpy as np
import pytest

from contract.percept import LandmarkPercept, LeaderPercept, Percept
from controllers.laws import (
    Circling,
    ClassicalPursuit,
    ConstantBearing,
    DistanceMaintenance,
    Following,
    MotionCamouflage,
    perceived_position,
)
from robots.kinematics import heading_from_angle, step_arc
from robots.odometry import Pose2D
from trials.analysis.pairs import simulate_landmark_law, simulate_pair
from trials.analysis.pursuit import baseline_analysis, classify_pursuit
from vision.geometry import following_lyapunov, pair_geometry, truth_leader_percept, virtual_loom


def _leader_percept(alpha: float = 0.3) -> Percept:
    return Percept(t=0.0, speed=1.0, leader=LeaderPercept(
        alpha=alpha, r_x=3.0, r_y=0.5, virtual_loom=0.01, bearing=0.16))


@pytest.mark.parametrize(("factory", "name"), [
    (lambda: Following(k=0.0), "k"),
    (lambda: Following(k=-1.0), "k"),
    (lambda: ClassicalPursuit(mu=0.0), "mu"),
    (lambda: ConstantBearing(mu=-2.0), "mu"),
    (lambda: ConstantBearing(phi=2.0), "phi"),
    (lambda: MotionCamouflage(mu=1.0), "mu"),
    (lambda: DistanceMaintenance("b", "c", side=1, k_e=0.0), "k_e"),
    (lambda: DistanceMaintenance("b", "c", side=1, k_psi=-1.0), "k_psi"),
    (lambda: DistanceMaintenance("b", "c", side=1, offset=0.0), "offset"),
    (lambda: DistanceMaintenance("b", "c", side=0), "side"),
    (lambda: Circling("pole", side=-1, radius=-2.0), "radius"),
    (lambda: Circling("pole", side=-1, k_eta=0.0), "k_eta"),
    (lambda: Circling("pole", side=-1, k_rho=float("nan")), "k_rho"),
])
def test_bad_gains_name_the_parameter(factory, name: str) -> None:
    with pytest.raises(ValueError, match=rf"^{name} must"):
        factory()


def test_following_is_eq6_and_not_ready_without_leader() -> None:
    assert Following(k=2.0)(_leader_percept(0.3)) == pytest.approx(-2.0 * math.sin(0.3))
    assert Following()(Percept(t=0.0, speed=1.0)) == 0.0
    invalid = Percept(t=0.0, speed=1.0, leader=LeaderPercept(
        alpha=0.3, r_x=3.0, r_y=0.5, virtual_loom=0.0, bearing=0.1, valid=False, reason="lost"))
    assert not Following().ready(invalid) and Following()(invalid) == 0.0


@pytest.mark.parametrize("starts", [60, pytest.param(200, marks=pytest.mark.slow)])
def test_theorem2_lyapunov_decreases_and_alpha_converges(starts: int) -> None:
    """Random starts (60; 200 in the slow suite), r_x > 0, alpha in (-pi+0.1, pi-0.1), k in
    [0.1, 5], equal speeds."""
    rng = np.random.default_rng(2014)
    v = 1.0
    worst_increase, worst_alpha, worst_loom = -np.inf, 0.0, 0.0
    for _ in range(starts):
        k = rng.uniform(0.1, 5.0)
        alpha0 = rng.uniform(-math.pi + 0.1, math.pi - 0.1)
        dist, bearing0 = rng.uniform(1.0, 20.0), rng.uniform(-1.4, 1.4)  # leader ahead: r_x > 0
        rf, xf = np.zeros(2), heading_from_angle(0.0)
        rl = dist * heading_from_angle(bearing0)
        xl = heading_from_angle(-alpha0)  # x_l . y_f = -sin(alpha0)
        assert pair_geometry(rf, xf, rl, xl).alpha == pytest.approx(alpha0)
        law, h = Following(k=k), min(0.05, 0.05 / (k * v))
        n = int(math.ceil(15.0 / (k * v) / h))
        lyap = following_lyapunov(xf, xl)
        for _ in range(n):
            percept = Percept(t=0.0, speed=v, leader=truth_leader_percept(rf, xf, v, rl, xl, v))
            rf, xf = step_arc(rf, xf, v, law(percept), h)
            rl, xl = step_arc(rl, xl, v, 0.0, h)
            new = following_lyapunov(xf, xl)
            worst_increase = max(worst_increase, new - lyap)
            lyap = new
        pg = pair_geometry(rf, xf, rl, xl)
        lam = virtual_loom(pg.r_x, pg.alpha, v)
        worst_alpha = max(worst_alpha, abs(pg.alpha))
        worst_loom = max(worst_loom, abs(lam.value))
    assert worst_increase <= 1e-9
    assert worst_alpha < 1e-3
    assert worst_loom < 1e-3


def _random_chase_start(rng: np.random.Generator) -> Pose2D:
    """Behind and to one side of a leader at the origin heading +x, pointing roughly at it."""
    y0 = rng.uniform(8.0, 15.0) * rng.choice([-1.0, 1.0])
    x0 = rng.uniform(-15.0, -5.0)
    return Pose2D(x0, y0, math.atan2(-y0, -x0) + rng.uniform(-1.0, 1.0))


# Each law from 50 random starts against a straight leader. CP and CB chase a leader at half
# their speed and are judged while the baseline still turns (t > 4 s, |r| > 2 m); MC flies at
# the leader's speed and is judged after 25 s.
PURSUIT_CASES = [
    ("CP", lambda: ClassicalPursuit(mu=2.0), 0.5, 12.0, 4.0),
    ("CB", lambda: ConstantBearing(phi=math.radians(30.0), mu=2.0), 0.5, 12.0, 4.0),
    ("MC", lambda: MotionCamouflage(mu=5.0), 1.0, 30.0, 25.0),
]


@pytest.mark.parametrize("starts", [20, pytest.param(50, marks=pytest.mark.slow)])
@pytest.mark.parametrize(("manifold", "factory", "leader_speed", "duration", "settle"),
                         PURSUIT_CASES, ids=[c[0] for c in PURSUIT_CASES])
def test_pursuit_law_reaches_its_manifold_and_is_classified(
        manifold: str, factory, leader_speed: float, duration: float, settle: float,
        starts: int) -> None:
    """Random chase starts (20; 50 in the slow suite)."""
    rng = np.random.default_rng({"CP": 1, "CB": 2, "MC": 3}[manifold])
    law = factory()
    for _ in range(starts):
        run = simulate_pair(law, _random_chase_start(rng), Pose2D(0.0, 0.0, 0.0),
                            follower_speed=1.0, leader_speed=leader_speed,
                            duration=duration, dt=0.02)
        b = baseline_analysis(run.t, run.follower_position, run.leader_position,
                              run.follower_heading)
        window = (run.t > settle) & (b.distance > 2.0)
        assert window.sum() > 50
        eta, los_rate = b.heading_baseline_angle[window], b.los_rate[window]
        if manifold == "CP":
            assert np.max(np.abs(eta)) < math.radians(1.0)
        elif manifold == "CB":
            assert np.max(np.abs(eta - law.phi)) < math.radians(1.0)
        else:
            assert np.max(np.abs(los_rate)) < 1e-3
        fit = classify_pursuit(run.t[window], run.follower_position[window],
                               run.leader_position[window], run.follower_heading[window])
        assert fit.manifold == manifold, fit.residuals


def test_weaving_follower_is_on_no_manifold() -> None:
    t = np.linspace(0.0, 20.0, 1001)
    leader = np.column_stack([t, np.zeros_like(t)])
    follower = np.column_stack([t - 3.0, -2.0 + 1.0 * np.sin(0.8 * t)])
    fit = classify_pursuit(t, follower, leader)
    assert fit.manifold == "none"
    assert all(fit.residuals[m] > fit.tolerances[m] for m in ("MC", "CP", "CB"))


def test_circling_holds_the_pole_abeam_at_radius() -> None:
    """u_c with the pole on the right (as in the corridor) from several starts."""
    rng = np.random.default_rng(7)
    radius = 2.0
    for _ in range(5):
        start = Pose2D(rng.uniform(-8, -4), rng.uniform(0.5, 4.0), rng.uniform(-0.5, 0.5))
        law = Circling("pole", side=-1, radius=radius)
        run = simulate_landmark_law(law, start, {"pole": (0.0, 0.0)}, speed=1.0,
                                    duration=60.0, dt=0.02)
        settled = run.t > 30.0
        dist = np.linalg.norm(run.position[settled], axis=1)
        assert np.max(np.abs(dist - radius)) / radius < 0.02
        # abeam on the right: the pole is along -y_f
        to_pole = -run.position[settled] / dist[:, None]
        right = np.column_stack([run.heading[settled, 1], -run.heading[settled, 0]])
        assert np.min(np.sum(to_pole * right, axis=1)) > math.cos(math.radians(2.0))


def test_distance_maintenance_keeps_offset_and_heads_parallel() -> None:
    rng = np.random.default_rng(8)
    lms = {"b": (0.0, 3.0), "c": (40.0, 5.0)}
    p1, p2 = np.array(lms["b"]), np.array(lms["c"])
    along = (p2 - p1) / np.linalg.norm(p2 - p1)
    normal = np.array([-along[1], along[0]])
    for _ in range(5):
        start = Pose2D(-10.0, rng.uniform(-2.0, 2.0), rng.uniform(-0.4, 0.4))
        law = DistanceMaintenance("b", "c", side=1, offset=1.5)
        run = simulate_landmark_law(law, start, lms, speed=1.0, duration=45.0, dt=0.02)
        judged = (run.position[:, 0] > 12.0) & (run.position[:, 0] < 32.0)
        assert judged.sum() > 100
        offset = (p1 - run.position[judged]) @ normal  # chord on the left: positive
        angle = np.arctan2(run.heading[judged] @ normal, run.heading[judged] @ along)
        assert np.max(np.abs(offset - 1.5)) / 1.5 < 0.02
        assert np.max(np.abs(angle)) < math.radians(1.0)


def test_laws_use_perceived_quantities_only() -> None:
    """u_d from (tau, eta, v) alone, without a lateral measurement, for features ahead."""
    v = 2.0
    lm_b = LandmarkPercept("b", bearing=math.atan2(3.0, 4.0), time_to_transit=4.0 / v,
                           loom=v / 4.0)
    lm_c = LandmarkPercept("c", bearing=math.atan2(3.0, 14.0), time_to_transit=14.0 / v,
                           loom=v / 14.0)
    assert perceived_position(lm_b, v) == pytest.approx((4.0, 3.0))
    percept = Percept(t=0.0, speed=v, landmarks={"b": lm_b, "c": lm_c})
    law = DistanceMaintenance("b", "c", side=1, offset=1.0)
    psi, e = law.chord(percept)
    assert psi == pytest.approx(0.0, abs=1e-12) and e == pytest.approx(3.0)
    assert law(percept) == pytest.approx(law.k_e * (3.0 - 1.0))
    # without c it is not ready: "c" missing
    assert not law.ready(Percept(t=0.0, speed=v, landmarks={"b": lm_b}))
    assert law(Percept(t=0.0, speed=v, landmarks={"b": lm_b})) == 0.0


def test_perceived_geometry_of_a_landmark_ahead_by_hand() -> None:
    """A forward camera (no lateral measurement) sees a landmark at body (4, 3) m from a
    vehicle at 2 m/s: τ = 2 s, η = atan2(3, 4). Its range is the 3-4-5 triangle's hypotenuse,
    5 m, and its position (4, 3); a non-positive τ at a bearing ahead (noise, or an
    unbounded placeholder) gives neither."""
    v = 2.0
    ahead = LandmarkPercept("b", bearing=math.atan2(3.0, 4.0), time_to_transit=4.0 / v,
                            loom=v / 4.0)
    assert Circling("b", side=1).perceived_range(
        Percept(t=0.0, speed=v, landmarks={"b": ahead})) == pytest.approx(5.0, abs=1e-12)
    for tau in (-2.0, 0.0):
        odd = LandmarkPercept("b", bearing=0.3, time_to_transit=tau, loom=0.0)
        assert perceived_position(odd, v) is None
        assert Circling("b", side=1).perceived_range(
            Percept(t=0.0, speed=v, landmarks={"b": odd})) is None


@pytest.mark.parametrize("law", [ClassicalPursuit(), ConstantBearing(), MotionCamouflage()])
def test_pursuit_laws_divided_by_the_speed_wait_for_a_moving_vehicle(law) -> None:
    """The pursuit baselines' curvature is a rate over the speed: at rest they are not ready
    (and steer straight) instead of dividing by zero; Following (u_f = -k sin α) needs no
    speed."""
    leader = LeaderPercept(alpha=0.3, r_x=3.0, r_y=0.5, virtual_loom=0.0, bearing=0.16,
                           bearing_rate=0.05)
    still = Percept(t=0.0, speed=0.0, leader=leader)
    assert not law.ready(still) and law(still) == 0.0
    assert law.ready(Percept(t=0.0, speed=1.0, leader=leader))
    assert Following().ready(still) and Following()(still) == pytest.approx(-math.sin(0.3))
