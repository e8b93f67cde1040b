"""The Gymnasium environments: the env checker, determinism, clean PyBullet clients, bad input,
the supervisor as a policy against ``loomlab run``, vector environments with autoreset."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pybullet as pb
import pytest
from gymnasium.utils.env_checker import check_env

import trials.gym  # noqa: F401  (registers the environments)
from controllers.tau_balancing import TauBalancingConfig
from trials.gym import ENVIRONMENTS, EnvSettingsError, SupervisorPolicy
from trials.gym.observation import PerceptLayout
from trials.sim.trial import Trial, TrialConfig


def free_client_id() -> int:
    """The id the next PyBullet client gets: the lowest free slot, so a leaked client shows as a
    higher id."""
    cid = pb.connect(pb.DIRECT)
    pb.disconnect(physicsClientId=cid)
    return cid


def episode(env, policy, seed: int, max_steps: int = 10_000):
    obs, info = env.reset(seed=seed)
    policy.reset()
    for _ in range(max_steps):
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            return info
    raise AssertionError("episode did not end")


@pytest.mark.parametrize("env_id", sorted(ENVIRONMENTS))
def test_env_checker_passes_without_warnings(env_id: str) -> None:
    env = gymnasium.make(env_id, render_mode="rgb_array", resolution=(160, 120))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_kinematic_dynamics_pass_the_checker_and_render_the_map() -> None:
    """The checker makes the environment again with render_mode="rgb_array": without a camera
    the kinematic corridor renders its map by default."""
    env = gymnasium.make("loomlab/CorridorPercept-v0", dynamics="kinematic")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()
    env = gymnasium.make("loomlab/CorridorPercept-v0", dynamics="kinematic",
                         render_mode="rgb_array")
    env.reset(seed=0)
    assert env.unwrapped.settings.render_view == "map" and env.render().shape[1] == 480
    env.close()


def test_dict_observations_and_the_map_pass_the_checker() -> None:
    env = gymnasium.make("loomlab/Corridor-v0", observation="dict", render_mode="rgb_array",
                         render_view="map", resolution=(64, 48), perception="truth")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    obs, _ = env.reset(seed=2)
    assert obs["image"].shape == (48, 64, 3) and obs["image"].dtype == np.uint8
    assert obs["percept"] in env.observation_space["percept"]
    frame = env.render()
    assert frame.ndim == 3 and frame.dtype == np.uint8 and frame.shape[1] == 480
    env.close()


def test_same_seed_and_actions_give_bit_identical_episodes() -> None:
    actions = np.random.default_rng(5).uniform(-1, 1, (40, 1)).astype(np.float32)

    def roll():
        env = gymnasium.make("loomlab/CorridorPercept-v0")
        out = [env.reset(seed=11)[0]]
        rewards = []
        for a in actions:
            obs, r, term, trunc, _ = env.step(a)
            out.append(obs)
            rewards.append(r)
            if term or trunc:
                break
        env.close()
        return np.array(out), np.array(rewards)

    (o1, r1), (o2, r2) = roll(), roll()
    assert o1.shape == o2.shape and np.array_equal(o1, o2) and np.array_equal(r1, r2)
    assert np.ptp(o1[:, -1]) > 0.1  # the actions did steer (yaw rate varied)


def test_close_twice_and_resets_leave_no_client_open() -> None:
    before = free_client_id()
    env = gymnasium.make("loomlab/CorridorPercept-v0")
    for seed in range(5):
        env.reset(seed=seed)
        env.step(env.action_space.sample())
    env.close()
    env.close()
    assert free_client_id() == before


@pytest.mark.slow
def test_200_resets_grow_rss_by_less_than_5_percent() -> None:
    import psutil  # a test extra: the leak test must not skip for want of it
    proc = psutil.Process()
    env = gymnasium.make("loomlab/CorridorPercept-v0")
    for seed in range(20):  # warm caches (textures, imports) before the baseline
        env.reset(seed=seed)
    base = proc.memory_info().rss
    for seed in range(200):
        env.reset(seed=seed)
        env.step(env.action_space.sample())
    grown = proc.memory_info().rss / base - 1.0
    env.close()
    assert grown < 0.05, f"RSS grew {grown:.1%} over 200 resets"


@pytest.mark.parametrize("kwargs, name", [
    ({"world": "no-such-world"}, "world"),
    ({"resolution": (0, 240)}, "resolution"),
    ({"collision_penalty": -1.0}, "collision_penalty"),
    ({"dynamics": "kinematic", "perception": "vision"}, "kinematic"),
    ({"observation": "pixels"}, "observation"),
    ({"camera_noise": {"blur_samples": 0}}, "blur_samples"),
    ({"vision": {"loom.window": 1.0}}, "unknown field 'window' of LoomConfig"),
    ({"vision": {"loom.fit_window_s": -1.0}}, "fit_window_s must be a finite number > 0"),
    ({"vision": {"loom.fit_window_s": 1e308}}, "fit_window_s must be a finite number <= 60"),
    ({"vision": 3}, "vision must be an EstimatorConfig or a dict"),
    ({"vision": {"n_regions": 0}}, "n_regions must be an integer >= 1"),
    ({"vision": {"loom.fit_window_s": 0.6}}, "perception='truth' runs none"),
    ({"foo": 1, "worlds": "x"}, "unknown arguments foo, worlds; known: observation, world,"),
    ({"hfov_deg": 180}, "hfov_deg must be a finite number > 0 and < 180"),
    ({"time_limit_s": 1e308}, "time_limit_s must be a finite number <= 3600"),
    ({"world": None}, "world must be a world's name or a world file"),
    ({"world": ""}, "world must be a world's name or a world file"),
    ({"scale": 0.05}, "the rover .* does not fit world 'bamberger-corridor'"),
    ({"world": "wall-corridor", "scale": 0.3}, "does not fit world 'wall-corridor'"),
    ({"entry_noise": "yes"}, "^loomlab env: entry_noise must be True or False, got 'yes'$"),
    ({"dynamics": "kinematic", "camera_noise": {"pixel_std": 3.0}},
     "camera_noise is a camera's, and dynamics='kinematic' has no camera"),
])
def test_bad_kwargs_raise_one_clear_error_at_make(kwargs, name) -> None:
    before = free_client_id()
    with pytest.raises(EnvSettingsError, match=name):
        gymnasium.make("loomlab/CorridorPercept-v0", **kwargs)
    assert free_client_id() == before


@pytest.mark.parametrize("action", [[float("nan")], [1.5], [0.0, 0.0], "left"])
def test_a_bad_action_raises_a_value_error_naming_it_and_closes_the_client(action) -> None:
    before = free_client_id()
    env = gymnasium.make("loomlab/CorridorPercept-v0", disable_env_checker=True)
    env.reset(seed=0)
    assert free_client_id() == before + 1
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    assert free_client_id() == before
    env.reset(seed=0)  # usable again after a reset
    env.close()


def test_supervisor_policy_drives_the_path_of_loomlab_run() -> None:
    """``loomlab run --perception truth --seed 3`` (its trial: the defaults with truth
    perception) against the policy's episode."""
    env = gymnasium.make("loomlab/CorridorPercept-v0")
    info = episode(env, SupervisorPolicy(env), seed=3)
    got = env.unwrapped.trial_run.result
    env.close()
    want = Trial(TrialConfig(seed=3, perception="truth")).run()
    assert info["outcome"] == want.outcome == "goal"
    assert got.path().shape == want.path().shape
    assert np.max(np.linalg.norm(got.path() - want.path(), axis=1)) < 0.01
    assert [s.to_primitive for s in got.switches] == [s.to_primitive for s in want.switches]
    assert info["metrics"]["path_length_m"] == pytest.approx(want.metrics["path_length_m"],
                                                             abs=0.01)


def test_the_curvature_bound_scales_as_the_strategys_curvatures() -> None:
    """``u_max`` is given at scale 1: at scale ``s`` the bound is ``u_max / s``, as tau
    balancing's own bound (``TauBalancingConfig.at_scale``) and the supervisor's curvatures
    scale; the wheel-speed bound is the rover's and does not."""
    bounds = {}
    for scale in (1.0, 0.5, 0.3):
        for action in ("curvature", "wheels"):
            env = gymnasium.make("loomlab/CorridorPercept-v0", scale=scale, action=action,
                                 dynamics="kinematic")
            bounds[scale, action] = env.unwrapped.action_scale.tolist()
            env.close()
    tau = TauBalancingConfig()
    for scale in (0.5, 0.3):
        assert bounds[scale, "curvature"][0] == pytest.approx(2.0 / scale)
        assert bounds[scale, "curvature"][0] / bounds[1.0, "curvature"][0] == pytest.approx(
            tau.at_scale(scale).max_curvature / tau.max_curvature)
        assert bounds[scale, "wheels"] == bounds[1.0, "wheels"] == [30.0, 30.0]


def test_at_scale_0_3_the_policy_drives_the_scaled_trials_path_unclipped() -> None:
    """At scale 0.3 the supervisor circles the pole at ``1 / (1.5 · 0.3)`` = 2.2 1/m, above a
    bound of 2 1/m that does not scale: its actions were clipped on 11 ticks and the path
    left the trial's by 6 mm. With the scaled bound no action saturates and the path is the
    trial's within 1 cm x 0.3."""
    env = gymnasium.make("loomlab/CorridorPercept-v0", scale=0.3)
    policy = SupervisorPolicy(env)
    obs, info = env.reset(seed=0)
    policy.reset()
    actions = []
    while True:
        actions.append(float(policy(obs)[0]))
        obs, _, terminated, truncated, info = env.step(actions[-1])
        if terminated or truncated:
            break
    got = env.unwrapped.trial_run.result
    env.close()
    want = Trial(TrialConfig(seed=0, perception="truth", scale=0.3)).run()
    assert info["outcome"] == want.outcome == "goal"
    assert max(abs(a) for a in actions) < 1.0
    assert got.path().shape == want.path().shape
    assert np.max(np.linalg.norm(got.path() - want.path(), axis=1)) < 0.01 * 0.3


def test_in_a_wall_corridor_the_policy_balances_on_the_observed_bands() -> None:
    """``wall-corridor``, whose plan steers by tau balancing: the percept vector ends with
    the five bands' τ and validity, the env checker passes, and the policy (tau balancing on
    the decoded bands) drives the path of ``loomlab run --world wall-corridor --perception
    truth``. The same policy with the bands zeroed out of its observations (the ablation) has
    nothing to balance, holds its course and hits a wall."""
    env = gymnasium.make("loomlab/CorridorPercept-v0", world="wall-corridor")
    layout = env.unwrapped.layout
    assert layout.size == 6 * len(layout.landmark_ids) + 18
    assert layout.names[-2:] == ["region.extreme_right.tau_s", "region.extreme_right.valid"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    policy = SupervisorPolicy(env)
    info = episode(env, policy, seed=3)
    got = env.unwrapped.trial_run.result
    want = Trial(TrialConfig(world="wall-corridor", seed=3, perception="truth")).run()
    assert info["outcome"] == want.outcome == "goal"
    assert np.max(np.linalg.norm(got.path() - want.path(), axis=1)) < 0.01

    class Blindfolded:
        """The policy without the bands' entries."""

        def reset(self) -> None:
            policy.reset()

        def __call__(self, obs: np.ndarray) -> np.ndarray:
            return policy(np.where(np.arange(layout.size) >= layout.size - 10, 0.0, obs))

    assert episode(env, Blindfolded(), seed=3)["outcome"] == "collision"
    env.close()


@pytest.mark.slow
def test_supervisor_policy_reaches_the_goal_for_10_of_10_seeds() -> None:
    env = gymnasium.make("loomlab/CorridorPercept-v0")
    policy = SupervisorPolicy(env)
    for seed in range(10):
        info = episode(env, policy, seed)
        got = env.unwrapped.trial_run.result.path()
        # loomlab run's trial, with the frames of its video rendered
        want = Trial(TrialConfig(seed=seed, perception="truth", render_frames=True)).run().path()
        assert info["outcome"] == "goal", seed
        assert np.max(np.linalg.norm(got - want, axis=1)) < 0.01, seed
    env.close()


def test_wheel_speed_actions_drive_the_curvature_path() -> None:
    """The supervisor's wheel speeds (``action="wheels"``) and its curvature drive one path."""
    paths = []
    for action in ("curvature", "wheels"):
        env = gymnasium.make("loomlab/CorridorPercept-v0", action=action, time_limit_s=4.0)
        obs, info = env.reset(seed=1)
        while True:
            obs, _, term, trunc, info = env.step(info["supervisor_action"])
            if term or trunc:
                break
        paths.append(env.unwrapped.trial_run.result.path())
        env.close()
    assert paths[0].shape == paths[1].shape and len(paths[0]) > 100
    assert np.max(np.linalg.norm(paths[0] - paths[1], axis=1)) < 0.01


def test_reward_is_progress_minus_effort_and_a_collision_is_penalised() -> None:
    """A constant left turn (u = 0.6 1/m) from the mean entry pose runs into the woods: the
    summed reward against the progress the poses in ``info`` measure along the entry-to-goal
    line, the effort of the action and the penalty."""
    env = gymnasium.make("loomlab/CorridorPercept-v0", effort_weight=0.5,
                         collision_penalty=7.0, entry_noise=False)
    _, info = env.reset(seed=0)
    world = env.unwrapped.world
    goal = np.mean(np.asarray(world.goal.line, float), axis=0)
    axis = (goal - world.start.mean) / np.linalg.norm(goal - world.start.mean)
    p0, total, steps = info["pose"][:2], 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(np.array([0.3], np.float32))
        total, steps = total + r, steps + 1
        if term or trunc:
            break
    env.close()
    progress = float(np.dot(info["pose"][:2] - p0, axis))
    assert info["outcome"] == "collision" and term and not trunc
    effort = 0.5 * float(np.float32(0.3)) ** 2
    assert total == pytest.approx(progress - effort * steps - 7.0, abs=1e-9)


def _drive(env, action: float):
    """Reset (seed 0) and step ``action`` until the episode ends: (first pose, total reward,
    steps, last info, terminated, truncated)."""
    _, info = env.reset(seed=0)
    p0, total, steps = info["pose"].copy(), 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(np.array([action], np.float32))
        total, steps = total + r, steps + 1
        if term or trunc:
            return p0, total, steps, info, term, trunc


def test_leaving_the_bounds_terminates_without_the_collision_penalty() -> None:
    """The open field (bounds |y| <= 12 m, the pole far away): a constant left turn of
    curvature 0.1 1/m from (0, 1.5) heading along x runs on the circle of radius 10 m about
    (0, 11.5) and leaves the bounds where that circle crosses y = 12 (at the turn
    acos(-0.05), closed form). The episode terminates (not truncated), and its reward is the
    progress minus the effort, without the collision penalty."""
    env = gymnasium.make("loomlab/CorridorPercept-v0", world="open-field-pole",
                         dynamics="kinematic", entry_noise=False, effort_weight=0.5,
                         collision_penalty=7.0)
    a = 0.1 / 2.0  # curvature / u_max
    p0, total, steps, info, term, trunc = _drive(env, a)
    world = env.unwrapped.world
    env.close()
    assert info["outcome"] == "out_of_bounds" and term and not trunc
    assert tuple(p0) == (0.0, 1.5, 0.0)
    phi = math.acos(-0.05)
    x, y, theta = info["pose"]
    assert 12.0 < y <= 12.0 + 1.0 / 30 and theta == pytest.approx(phi, abs=0.01)
    assert x == pytest.approx(10.0 * math.sin(phi), abs=0.01)
    goal = np.mean(np.asarray(world.goal.line, float), axis=0)
    axis = (goal - world.start.mean) / np.linalg.norm(goal - world.start.mean)
    progress = float(np.dot(info["pose"][:2] - p0[:2], axis))
    effort = 0.5 * float(np.float32(a)) ** 2
    assert total == pytest.approx(progress - effort * steps, abs=1e-9)


def test_a_kinematic_rover_collides_when_its_footprint_reaches_the_pole() -> None:
    """The kinematic corridor's contact: a right turn whose circle runs through the pole's
    centre (radius 34.08 m from (0, 1.5) heading along x to (10, 0), closed form) ends in a
    collision once the footprint circle reaches the pole's surface, within one control tick's
    travel (1/30 m at 1 m/s), not before and not when the rover's centre is at the pole."""
    from robots.urdf import RoverSpec

    env = gymnasium.make("loomlab/CorridorPercept-v0", world="open-field-pole",
                         dynamics="kinematic", entry_noise=False)
    radius = (10.0 ** 2 + 1.5 ** 2) / (2 * 1.5)
    _, _, _, info, term, trunc = _drive(env, -1.0 / radius / 2.0)
    env.close()
    assert info["outcome"] == "collision" and term and not trunc
    reach = RoverSpec().footprint_radius + 0.15  # the pole's radius
    d = math.hypot(info["pose"][0] - 10.0, info["pose"][1])
    assert reach - 1.0 / 30 < d <= reach


def test_the_action_spaces_bounds_are_valid_actions() -> None:
    """Box(-1, 1) is closed: its low and high (gymnasium's ``contains``) step like any other
    action, for curvature and wheel-speed actions."""
    for action in ("curvature", "wheels"):
        env = gymnasium.make("loomlab/CorridorPercept-v0", dynamics="kinematic", action=action)
        env.reset(seed=0)
        for a in (env.action_space.high, env.action_space.low):
            assert env.action_space.contains(a)
            env.step(a)
        env.close()


def test_percept_layout_round_trips_a_truth_percept() -> None:
    trial = Trial(TrialConfig(seed=4, perception="truth", leader=True))
    run = trial.start()
    for _ in range(40):
        run.act()
    percept = run.percept
    layout = PerceptLayout([lm.id for lm in trial.world.landmarks])
    back = layout.decode(layout.encode(percept), t=percept.t)
    run.close()
    for lid, lm in percept.landmarks.items():
        got = back.landmarks[lid]
        assert (got.time_to_transit, got.loom, got.bearing, got.lateral, got.valid) == (
            lm.time_to_transit, lm.loom, lm.bearing, lm.lateral, lm.valid)
    lead = percept.leader
    assert (back.leader.alpha, back.leader.r_x, back.leader.r_y) == (lead.alpha, lead.r_x,
                                                                     lead.r_y)
    assert back.leader.bearing == pytest.approx(lead.bearing, abs=1e-12)
    assert (back.speed, back.yaw_rate) == (percept.speed, percept.yaw_rate)


def test_kinematic_dynamics_drive_the_physics_path_within_1_cm() -> None:
    paths = {}
    for dynamics in ("kinematic", "physics"):
        env = gymnasium.make("loomlab/CorridorPercept-v0", dynamics=dynamics,
                             odometry_noise="none")
        info = episode(env, SupervisorPolicy(env), seed=2)
        assert info["outcome"] == "goal", dynamics
        paths[dynamics] = env.unwrapped.trial_run.result.path()
        env.close()
    n = min(len(p) for p in paths.values())
    dev = np.linalg.norm(paths["kinematic"][:n] - paths["physics"][:n], axis=1)
    assert dev.max() < 0.01  # the wheels barely slip under physics at 1 m/s


def test_async_vector_env_autoresets_across_episode_ends() -> None:
    """Two async sub-environments with a 0.5 s time limit (15 ticks): the step after each
    truncation returns the next episode's first observation, which a single environment
    reproduces for the same seeds."""
    kw = {"time_limit_s": 0.5, "dynamics": "kinematic"}
    envs = gymnasium.make_vec("loomlab/CorridorPercept-v0", num_envs=2,
                              vectorization_mode="async", **kw)
    obs, info = envs.reset(seed=40)
    assert list(info["seed"]) == [40, 41]
    first, rows, ends = obs.copy(), [], []
    for _ in range(2 * 16 + 1):
        obs, _, term, trunc, info = envs.step(np.zeros((2, 1), np.float32))
        rows.append(obs.copy())
        ends.append(bool(trunc[0] or term[0]))
    envs.close()
    assert sum(ends) == 2 and ends.index(True) == 14  # ticks 1..15: truncated at the 15th
    single = gymnasium.make("loomlab/CorridorPercept-v0", **kw)
    o, _ = single.reset(seed=40)
    assert np.array_equal(o, first[0])
    for _ in range(15):
        single.step(np.zeros(1, np.float32))
    o, _ = single.reset()  # what autoreset does: a reset without a seed
    assert np.array_equal(o, rows[15][0])
    single.close()


def test_sync_vector_env_gives_each_sub_env_its_own_client_and_seed() -> None:
    envs = gymnasium.make_vec("loomlab/CorridorPercept-v0", num_envs=2,
                              vectorization_mode="sync")
    obs, info = envs.reset(seed=7)
    assert list(info["seed"]) == [7, 8] and not np.array_equal(obs[0], obs[1])
    for _ in range(5):
        obs, *_ = envs.step(np.zeros((2, 1), np.float32))
    clients = {e.unwrapped.trial_run.sim.client for e in envs.envs}
    assert len(clients) == 2
    envs.close()
    assert math.isfinite(float(obs.sum()))


def test_camera_noise_settings_reach_the_camera() -> None:
    """Brightness jitter (a per-frame gain) changes the frames of one seed against clean
    frames; with the same settings they are bit-identical."""
    def frame(noise):
        env = gymnasium.make("loomlab/Corridor-v0", perception="truth", resolution=(64, 48),
                             camera_noise=noise)
        obs, _ = env.reset(seed=0)
        env.close()
        return obs.astype(float)

    clean = frame({"pixel_std": 0.0})
    jitter = {"pixel_std": 0.0, "brightness_jitter": 0.2}
    assert np.array_equal(frame(jitter), frame(jitter))
    assert np.abs(frame(jitter) - clean).mean() > 1.0


def test_vision_settings_reach_the_estimator() -> None:
    """``vision={...}``: the estimator's settings (here a 1 s loom fit window): the same
    straight drive's percepts agree over the first frames, when both windows hold the same
    history, and differ after 1 s."""
    def observations(vision):
        env = gymnasium.make("loomlab/CorridorPercept-v0", perception="vision", vision=vision)
        obs, _ = env.reset(seed=0)
        out = [obs]
        for _ in range(45):
            out.append(env.step(np.zeros(1, np.float32))[0])
        env.close()
        return np.array(out)

    default = observations(None)
    long = observations({"loom.fit_window_s": 1.0, "tracker.history": 31})
    assert np.array_equal(default[:5], long[:5])
    assert (np.abs(default[35:] - long[35:]) > 1e-6).any(axis=1).all()


def test_calibration_errors_are_drawn_per_episode_from_its_seed() -> None:
    """Domain randomisation of the camera's calibration: ranges drawn per episode (the draw in
    ``info``, the same for the same seed), rendered as a trial with those errors renders."""
    ranges = {"mount_yaw_error_deg": (-3.0, 3.0), "focal_error_frac": (-0.05, 0.05)}
    kw = {"resolution": (160, 120), "perception": "truth",
          "calibration_error": {**ranges, "mount_roll_error_deg": 1.5}}
    env = gymnasium.make("loomlab/Corridor-v0", **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    draws = {}
    for seed in (4, 5, 4):
        obs, info = env.reset(seed=seed)
        drawn = info["calibration_error"]
        assert set(drawn) == set(ranges)
        assert all(lo <= drawn[k] <= hi for k, (lo, hi) in ranges.items())
        assert draws.setdefault(seed, drawn) == drawn  # the seed decides the draw
        trial = Trial(TrialConfig(seed=seed, perception="truth", width=160, height=120,
                                  render_frames=True, mount_roll_error_deg=1.5, **drawn))
        run = trial.start()
        np.testing.assert_array_equal(obs, run.frame.rgb)
        run.close()
        square = Trial(TrialConfig(seed=seed, perception="truth", width=160, height=120,
                                   render_frames=True)).start()
        assert not np.array_equal(obs, square.frame.rgb)  # the draw is what renders
        square.close()
    assert draws[4] != draws[5]
    env.close()
    for bad, why in (({"yaw": 1.0}, "unknown"), ({"focal_error_frac": (0.1, -0.1)}, "low must"),
                     ({"mount_yaw_error_deg": (0.0, 60.0)}, "yaw_offset_deg must be in"),
                     ({"principal_x_error_px": "2"}, "a number or a \\(low, high\\) pair")):
        with pytest.raises(EnvSettingsError, match=why):
            gymnasium.make("loomlab/Corridor-v0", calibration_error=bad)


def test_default_perception_and_a_range_whose_ends_meet() -> None:
    """docs/gym.md's defaults: truth perception for percept observations, vision for image and
    dict ones; and a calibration range whose low equals its high (not above it) draws that
    value in every episode."""
    from trials.gym.settings import env_settings

    assert {obs: env_settings(obs)[0].perception for obs in ("percept", "image", "dict")} == {
        "percept": "truth", "image": "vision", "dict": "vision"}
    settings, _, _ = env_settings("image", calibration_error={"mount_yaw_error_deg": (2.0, 2.0)})
    assert [settings.calibration(seed) for seed in (0, 9)] == [{"mount_yaw_error_deg": 2.0}] * 2


def test_supervisor_policy_reads_the_percept_of_dict_observations() -> None:
    """On ``observation="dict"`` the policy reads the ``percept`` entry: its action is the
    one the trial's own supervisor takes on that tick (``info["supervisor_action"]``); image
    observations alone it refuses."""
    env = gymnasium.make("loomlab/Corridor-v0", observation="dict", perception="truth",
                         resolution=(64, 48))
    policy = SupervisorPolicy(env)
    obs, info = env.reset(seed=1)
    for _ in range(20):
        action = policy(obs)
        np.testing.assert_array_equal(action, info["supervisor_action"])
        obs, _, term, trunc, info = env.step(action)
        assert not (term or trunc)
    env.close()
    images = gymnasium.make("loomlab/Corridor-v0", perception="truth", resolution=(64, 48))
    with pytest.raises(ValueError, match="needs percept observations"):
        SupervisorPolicy(images)
    images.close()


def test_supervisor_policy_refuses_what_is_not_its_env_or_observation() -> None:
    env = gymnasium.make("loomlab/CorridorPercept-v0")
    policy = SupervisorPolicy(env)
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"has shape \(3,\), the environment's is"):
        policy(obs[:3])
    assert np.isfinite(policy(obs)).all()  # the refused call did not advance the policy
    assert policy.ticks == 1
    with pytest.raises(TypeError, match="needs a loomlab corridor environment, got 'x'"):
        SupervisorPolicy("x")
    env.close()
