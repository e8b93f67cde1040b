"""Truth-mode populations: kinematic unicycles at the world's speed, exact percepts, every
vehicle running the integrated strategy (:class:`~trials.population.strategy.VectorStrategy`).

Vehicles emerge at the given times on the world's entry line (Gaussian position and heading of
the world's start model, Gaussian speed ``speed ± speed_std``), are stepped at ``rate_hz``
(the bats' cameras' 131.5 Hz) along exact arcs (:func:`robots.kinematics.step_arc`), and leave
when they cross the goal line ("goal"), touch an obstacle or the woods with their body radius
("collision"), leave the bounds ("out_of_bounds") or exceed ``max_time_s`` ("timeout").
Ticks with no vehicle in the corridor are skipped.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from contract.checks import check_number
from controllers.supervisor import COLLISION_TARGETS
from pathstats.emergence import check_span
from pathstats.tracks import Track
from robots.kinematics import heading_from_angle, step_arc
from trials.population.emergence import PAPER_RATE, PAPER_WINDOW, check_window, poisson_times
from trials.population.strategy import VectorStrategy
from trials.sim.config import default_supervisor_config
from worlds.types import World


@dataclass(frozen=True)
class PopulationConfig:
    """Settings of a population (lengths in m at the world's scale, times in s).

    Attributes:
        rate: Poisson emergence rate θ (1/s); ignored when ``times`` is given.
        window: emergence window (s).
        seed: the one seed of every random draw (emergence, entry, speeds).
        times: emergence times to use instead of a Poisson draw.
        rate_hz: control and sampling rate.
        speed_std: standard deviation of the speeds around the world's speed (m/s).
            ASSUMPTION: 0.5 m/s (the paper gives only the mean, 10.17 m/s).
        body_radius: a vehicle's footprint for collisions (m). ASSUMPTION: 0.15 m, half a
            bat's wingspan.
        max_time_s: a vehicle still flying after this long times out.
        heading_noise_std: standard deviation (rad) of Gaussian noise added to each vehicle's
            perceived heading every tick (0: exact percepts; the noise study uses it).
        heading_bias_std: standard deviation (rad) of a constant error of each vehicle's perceived
            heading (a misaligned camera or compass, drawn once per vehicle).
        landmarks: which remembered landmarks are perceived: ``"plan"`` (default) those the
            plans use, ``"all"`` every remembered one. The paper simulates only "after they
            pass feature 'a'"; with ``"all"`` the collision rule fires on ``a`` near the entry
            and the early ``u_d[b,c]`` steers about one vehicle in six into the woods
            (docs/populations.md).
        collision_target: the supervisor's reading of the collision-course rule,
            ``"next"`` (the leader plan's next primitive) or ``"feature"`` (the primitive of
            the feature on the collision course; :class:`controllers.supervisor.SupervisorConfig`).
    """

    rate: float = PAPER_RATE
    window: tuple[float, float] = PAPER_WINDOW
    seed: int = 0
    times: tuple[float, ...] | None = None
    rate_hz: float = 131.5
    speed_std: float = 0.5
    body_radius: float = 0.15
    max_time_s: float = 10.0
    heading_noise_std: float = 0.0
    heading_bias_std: float = 0.0
    landmarks: str = "plan"
    collision_target: str = "next"

    def __post_init__(self) -> None:
        if self.landmarks not in ("plan", "all"):
            raise ValueError(f"landmarks must be 'plan' or 'all', got {self.landmarks!r}")
        if self.collision_target not in COLLISION_TARGETS:
            raise ValueError(f"collision_target must be 'next' or 'feature', got "
                             f"{self.collision_target!r}")
        check_number("rate (1/s)", self.rate, gt=0)
        check_window(self.window)
        if self.times is not None and len(self.times):
            check_span(min(self.times), max(self.times), "times (emergence)")
        for name in ("rate_hz", "max_time_s"):
            check_number(name, getattr(self, name), gt=0)
        for name in ("speed_std", "body_radius", "heading_noise_std", "heading_bias_std"):
            check_number(name, getattr(self, name), ge=0)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["times"] = None if self.times is None else len(self.times)
        return d


@dataclass
class PopulationResult:
    """Tracks (one per vehicle, sampled every tick), their outcomes and every switch."""

    world: World
    config: PopulationConfig
    emergence: np.ndarray
    tracks: list[Track]
    outcomes: dict[str, str]
    switches: list[dict] = field(default_factory=list)
    leader_ticks: dict[str, int] = field(default_factory=dict)
    agent_steps: int = 0

    def outcome_counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for v in self.outcomes.values():
            out[v] = out.get(v, 0) + 1
        return out


class _Obstacles:
    """Fast collision test of points against the footprints, the solids and the woods (every
    wooded region: an edge on its own side of travel, or a polygon)."""

    def __init__(self, world: World, body_radius: float) -> None:
        items = list(world.landmarks) + list(world.scenery)
        self.centres = np.array([lm.position for lm in items], float).reshape(-1, 2)
        self.radii = np.array([lm.radius for lm in items], float) + body_radius
        self.edges = [(np.asarray(r.points, float), 1 if r.side >= 0 else -1)
                      for r in world.wooded_regions if not r.closed]
        self.polygons = any(r.closed for r in world.wooded_regions)
        self.geometry = None  # for wooded polygons and solids
        if self.polygons or world.solids:
            from worlds.geometry import WorldGeometry

            self.geometry = WorldGeometry(world, include_scenery=False)
        self.body = body_radius

    def hit(self, p: np.ndarray) -> np.ndarray:
        d2 = ((p[:, None, :] - self.centres[None]) ** 2).sum(axis=2)
        out = (d2 < self.radii[None] ** 2).any(axis=1)
        for e, side in self.edges:
            inside_x = (p[:, 0] >= e[0, 0]) & (p[:, 0] <= e[-1, 0])
            y_edge = np.interp(p[:, 0], e[:, 0], e[:, 1])
            out |= inside_x & ((p[:, 1] > y_edge - self.body) if side > 0
                               else (p[:, 1] < y_edge + self.body))
        g = self.geometry
        if g is not None and len(p):
            if self.polygons:
                out |= g.in_woods(p) | (g.distance_to_wood_edge(p) < self.body)
            if len(g.solids):
                out |= g.solids.nearest(p)[1] < self.body
        return out


def percept_landmarks(world: World, which: str = "plan") -> dict[str, tuple[float, float]]:
    """The landmarks ``id -> (x, y)`` a population's vehicles perceive (see
    :attr:`PopulationConfig.landmarks`)."""
    used = {i for p in (*world.plan, *world.leader_plan) for i in p.landmarks}
    return {lm.id: lm.position for lm in world.landmarks
            if lm.remembered and (which == "all" or lm.id in used)}


def entry_states(world: World, n: int, rng: np.random.Generator, speed_std: float, *,
                 body_radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entry positions (n, 2), headings (n,) and speeds (n,) from the world's Gaussian model,
    the positions clipped to the part of the entry line where a body of ``body_radius`` touches
    nothing (:meth:`worlds.geometry.WorldGeometry.entry_span`; draws inside it are kept)."""
    from worlds.geometry import WorldGeometry

    span = WorldGeometry(world).entry_span(body_radius)
    pos, head = world.start.sample(rng, n, span=span)
    v = world.vehicle.speed
    speed = np.clip(rng.normal(v, speed_std, n), 0.2 * v, None)
    return pos, head, speed


#: Emergences further apart than this start a new lane (a vehicle crosses the corridor in about
#: 1.3 s); a lane still occupied when the next one starts is merged with it and the run repeated.
LANE_GAP_S = 2.0


def lanes_of(ticks: np.ndarray, gap_ticks: int) -> np.ndarray:
    """Lane (independent corridor batch) of each vehicle: a new lane starts where the next
    spawn tick is more than ``gap_ticks`` after the previous one."""
    if len(ticks) == 0:
        return np.zeros(0, int)
    return np.concatenate([[0], np.cumsum(np.diff(ticks) > gap_ticks)])


def run_truth_population(world: World, config: PopulationConfig | None = None
                         ) -> PopulationResult:
    """Run a truth-mode population in ``world`` (see the module docstring).

    Vehicles interact only while they share the corridor, so runs of emergences separated by
    long gaps are simulated side by side as independent lanes, each on its own clock (one
    vectorised batch). Afterwards every lane is checked to have emptied before the next one's
    first vehicle appeared; lanes that overlapped are merged and the whole run repeated, so the
    result is that of one global simulation (without ``heading_noise_std``: white heading noise
    is drawn per tick over the lanes side by side, so its draws differ from a global run's,
    each vehicle's still independent Gaussian noise)."""
    cfg = config or PopulationConfig()
    why = world.no_supervisor_plan()
    if why is not None:  # a population flies the supervisor's plan
        raise ValueError(f"a population flies the supervisor's plan, and {why}")
    rng = np.random.default_rng(cfg.seed)
    times = (np.sort(np.asarray(cfg.times, float)) if cfg.times is not None
             else poisson_times(cfg.rate, cfg.window, rng))
    pos0, theta0, speed0 = entry_states(world, len(times), rng, cfg.speed_std,
                                        body_radius=cfg.body_radius)
    bias = np.random.default_rng([cfg.seed, 2]).normal(0.0, cfg.heading_bias_std, len(times))
    dt = 1.0 / cfg.rate_hz
    spawn = np.ceil(times / dt - 1e-9).astype(int)
    lane = lanes_of(spawn, int(LANE_GAP_S / dt))
    while True:
        result, last_tick = _simulate(world, cfg, times, pos0, heading_from_angle(theta0),
                                      speed0, spawn, lane, bias)
        n_lanes = int(lane.max()) + 1 if len(lane) else 0
        merge = [k for k in range(n_lanes - 1)
                 if last_tick[lane == k].max() >= spawn[lane == k + 1].min()]
        if not merge:
            return result
        for k in sorted(merge, reverse=True):  # lane k+1 joins lane k, later lanes move down
            lane = np.where(lane > k, lane - 1, lane)


def _simulate(world: World, cfg: PopulationConfig, times: np.ndarray, pos0: np.ndarray,
              head0: np.ndarray, speed0: np.ndarray, spawn: np.ndarray, lane: np.ndarray,
              bias: np.ndarray) -> tuple[PopulationResult, np.ndarray]:
    n_all = len(times)
    noise_rng = np.random.default_rng([cfg.seed, 1])
    remembered = percept_landmarks(world, cfg.landmarks)
    strategy = VectorStrategy(remembered, world.plan, world.leader_plan,
                              replace(default_supervisor_config(world),
                                      collision_target=cfg.collision_target))
    obstacles = _Obstacles(world, cfg.body_radius)
    g0, g1 = np.asarray(world.goal.line[0], float), np.asarray(world.goal.line[1], float)
    gdir = g1 - g0
    b = world.bounds
    dt = 1.0 / cfg.rate_hz
    max_ticks = int(np.ceil(cfg.max_time_s / dt))
    ids = [f"v{i:04d}" for i in range(n_all)]
    n_lanes = int(lane.max()) + 1 if n_all else 0
    lane_start = np.array([spawn[lane == k].min() for k in range(n_lanes)], int)
    local_spawn = spawn - lane_start[lane] if n_all else spawn
    order = np.argsort(local_spawn, kind="stable")

    def goal_side(p: np.ndarray) -> np.ndarray:
        return np.sign(gdir[0] * (p[:, 1] - g0[1]) - gdir[1] * (p[:, 0] - g0[0]))

    start_side = goal_side(pos0)
    rec_i: list[np.ndarray] = []
    rec_k: list[np.ndarray] = []
    rec_p: list[np.ndarray] = []
    outcome = np.full(n_all, "", dtype=object)
    last_tick = np.full(n_all, -1, int)
    switches: list[dict] = []
    leader_ticks = np.zeros(n_all, int)
    active = np.zeros(0, int)
    pos, head = np.zeros((0, 2)), np.zeros((0, 2))
    stage, last_u = np.zeros(0, int), np.zeros(0)
    nxt, k, steps = 0, 0, 0
    while nxt < n_all or len(active):
        new = []
        while nxt < n_all and local_spawn[order[nxt]] <= k:
            new.append(order[nxt])
            nxt += 1
        if new:
            idx = np.array(new)
            lag = spawn[idx] * dt - times[idx]  # from the emergence time to its tick
            active = np.concatenate([active, idx])
            pos = np.vstack([pos, pos0[idx] + (speed0[idx] * lag)[:, None] * head0[idx]])
            head = np.vstack([head, head0[idx]])
            stage = np.concatenate([stage, strategy.initial_stage(len(idx))])
            last_u = np.concatenate([last_u, np.zeros(len(idx))])
        if not len(active):
            k = int(local_spawn[order[nxt]])
            continue
        gtick = lane_start[lane[active]] + k
        rec_i.append(active)
        rec_k.append(gtick)
        rec_p.append(pos)
        last_tick[active] = gtick
        crossed = goal_side(pos) != start_side[active]
        hit = obstacles.hit(pos)
        out = ((pos[:, 0] < b.x_min) | (pos[:, 0] > b.x_max) | (pos[:, 1] < b.y_min)
               | (pos[:, 1] > b.y_max))
        late = (gtick - spawn[active]) > max_ticks
        gone = crossed | hit | out | late
        if gone.any():
            outcome[active[gone]] = np.where(crossed, "goal", np.where(
                hit, "collision", np.where(out, "out_of_bounds", "timeout")))[gone]
            keep = ~gone
            active, pos, head = active[keep], pos[keep], head[keep]
            stage, last_u = stage[keep], last_u[keep]
        if len(active):
            seen = head
            if cfg.heading_noise_std > 0 or cfg.heading_bias_std > 0:
                err = bias[active]
                if cfg.heading_noise_std > 0:
                    err = err + noise_rng.normal(0, cfg.heading_noise_std, len(active))
                seen = heading_from_angle(np.arctan2(head[:, 1], head[:, 0]) + err)
            before = stage.copy()
            res = strategy.step(pos, seen, speed0[active], stage, last_u, lane[active])
            steps += len(active)
            leader_ticks[active[res.leader >= 0]] += 1
            for j in np.flatnonzero(stage != before):
                switches.append({"vehicle": ids[active[j]],
                                 "t": float((lane_start[lane[active[j]]] + k) * dt),
                                 "from": strategy.labels[before[j]],
                                 "to": strategy.labels[stage[j]], "reason": res.reasons[j]})
            pos, head = step_arc(pos, head, speed0[active], res.u, dt)
        k += 1
    tracks = _tracks(ids, rec_i, rec_k, rec_p, dt)
    switches.sort(key=lambda e: (e["t"], e["vehicle"]))
    result = PopulationResult(world, cfg, times, tracks, dict(zip(ids, outcome, strict=True)),
                              switches, dict(zip(ids, leader_ticks.tolist(), strict=True)),
                              steps)
    return result, last_tick


def _tracks(ids, rec_i, rec_k, rec_p, dt) -> list[Track]:
    if not rec_i:
        return []
    i = np.concatenate(rec_i)
    k = np.concatenate(rec_k)
    p = np.vstack(rec_p)
    o = np.lexsort((k, i))
    i, k, p = i[o], k[o], p[o]
    cuts = np.flatnonzero(np.diff(i)) + 1
    return [Track(ids[ii[0]], kk * dt, pp) for ii, kk, pp in
            zip(np.split(i, cuts), np.split(k, cuts), np.split(p, cuts), strict=True)]
