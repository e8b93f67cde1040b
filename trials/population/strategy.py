"""The switching supervisor of :mod:`controllers.supervisor`, vectorised over N vehicles on
exact (truth) percepts.

Each vehicle has its own supervisor state (its stage in the default or the leader plan and its
last command); one call of :meth:`VectorStrategy.step` makes every vehicle's decisions of one
control tick with numpy, no Python loop over vehicles. The rules, the laws and their gains are
exactly those of :class:`~controllers.supervisor.Supervisor` and :mod:`controllers.laws` (a
test runs both on the same percepts and compares every command and switch):

- the leader of a vehicle is the nearest other vehicle ahead of it (``r_x > 0``) within the
  intersubjective distance (rule 1, ``u_f`` at the head of the leader plan, and back to the
  memory plan when it is gone);
- a collision course while following moves to the next primitive (rule 2), or with
  ``collision_target="feature"`` to the default plan's primitive of that feature: a copy of
  that stage, which rule 1 does not see as the head of a plan, continuing in the default plan;
- the nearest feature along ``x_f`` moves on (rule 3), ``u_c`` ends once its feature is abeam and
  the circle has turned the vehicle onto the next primitive.

Landmark percepts are exact: ``a = r·x_f``, ``c = r·y_f`` (so ``v τ = a`` and the lateral distance
``c`` is known, as :class:`~trials.sim.perception.TruthPerception` gives them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from contract.angles import wrap_angles
from controllers.laws import Circling, DistanceMaintenance
from controllers.supervisor import PrimitiveLike, SupervisorConfig

U_C, U_D, U_F = 0, 1, 2
#: the leader search uses a k-d tree from this many vehicles, with this many neighbours
TREE_FROM, TREE_K = 128, 12
_LAW_CODES = {"u_c": U_C, "u_d": U_D, "u_f": U_F}


def _label(p: PrimitiveLike) -> str:
    return f"{p.law}[{','.join(p.landmarks)}]"


@dataclass
class StepResult:
    """One tick of :meth:`VectorStrategy.step` for the n vehicles given.

    Attributes:
        u: curvature commands (1/m), (n,).
        leader: index (into the n vehicles) of each one's leader, -1 for none, (n,).
        switched: (n,) True where the stage changed this tick; ``reasons`` says why
            ("leader", "no_leader", "collision", "nearer", "circle_done"; the last rule applied).
    """

    u: np.ndarray
    leader: np.ndarray
    switched: np.ndarray
    reasons: np.ndarray


class VectorStrategy:
    """The integrated strategy for many vehicles at once (see the module docstring).

    Args:
        landmarks: remembered landmarks ``id -> (x, y)`` (m).
        plan, leader_plan: the world's plans (``leader_plan`` empty disables following).
        config: the supervisor's parameters (those of a single vehicle's supervisor).
    """

    def __init__(self, landmarks: Mapping[str, Sequence[float]], plan: Sequence[PrimitiveLike],
                 leader_plan: Sequence[PrimitiveLike], config: SupervisorConfig) -> None:
        self.ids = list(landmarks)
        self.xy = np.array([landmarks[k][:2] for k in self.ids], float).reshape(-1, 2)
        self.config = config
        index = {k: i for i, k in enumerate(self.ids)}
        if not plan:
            raise ValueError("VectorStrategy: the plan is empty")
        # with collision_target "feature", a copy of the default plan after both plans: the
        # stages a collision course leads to (rule 1 leaves them alone; each goes on to the
        # default plan's next)
        avoid = list(plan) if config.collision_target == "feature" else []
        stages = list(plan) + list(leader_plan) + avoid
        n_plans = len(plan) + len(leader_plan)
        self.labels = [_label(p) for p in stages]
        n_def = len(plan)
        self.default_head, self.leader_head = 0, (n_def if leader_plan else -1)
        s = len(stages)
        self.law = np.array([_LAW_CODES[p.law] for p in stages], int)
        self.side = np.array([p.side for p in stages], float)
        self.lm1 = np.array([index[p.landmarks[0]] if p.law != "u_f" else 0 for p in stages], int)
        self.lm2 = np.array([index[p.landmarks[1]] if p.law == "u_d" else 0 for p in stages], int)
        self.next = np.full(s, -1, int)
        for k in range(n_plans):
            if k + 1 < n_plans and (k + 1 != n_def):
                self.next[k] = k + 1
        for j in range(len(avoid)):
            self.next[n_plans + j] = j + 1 if j + 1 < n_def else -1
        # per landmark, the stage a collision course with it leads to (-1: the next one)
        self.avoid_stage = np.full(len(self.ids), -1, int)
        for j, p in enumerate(avoid):
            k = index.get(p.landmarks[0], -1)
            if k >= 0 and self.avoid_stage[k] < 0:
                self.avoid_stage[k] = n_plans + j
        # landmarks of the next primitive that the current one does not use (rule 3)
        self.new_mask = np.zeros((s, len(self.ids)), bool)
        for k in range(s):
            if self.next[k] >= 0:
                cur, nxt = stages[k], stages[self.next[k]]
                for i in nxt.landmarks:
                    if i != "leader" and i not in cur.landmarks:
                        self.new_mask[k, index[i]] = True
        self.head = np.zeros(s, bool)
        self.head[0] = True
        if leader_plan:
            self.head[n_def] = True
        c = config
        self.circling = Circling("x", 1, radius=c.circling_radius)
        self.distance = DistanceMaintenance("x", "y", 1, offset=c.distance_offset)
        self.limit = math.radians(c.exit_angle_deg)

    def initial_stage(self, n: int) -> np.ndarray:
        return np.full(n, self.default_head, int)

    def leaders(self, pos: np.ndarray, head: np.ndarray, group: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Index of each vehicle's nearest vehicle ahead within the intersubjective distance
        (-1 for none) and its ``r_x`` (m). With ``group`` (n,) ints, only vehicles of the same
        group see each other (independent corridors batched together).

        Up to :data:`TREE_FROM` vehicles every pair within a group is compared; beyond, a k-d
        tree (:class:`scipy.spatial.cKDTree`) gives each vehicle its ``TREE_K`` nearest
        neighbours in distance order, and the first of them that is ahead is the answer. A
        vehicle whose ``TREE_K`` neighbours are all within range and none ahead is compared
        with every vehicle, so the result is exact either way (a test compares the two)."""
        n = len(pos)
        if n < 2 or self.leader_head < 0:
            return np.full(n, -1, int), np.zeros(n)
        largest = n if group is None else int(np.bincount(group - group.min()).max())
        if largest >= TREE_FROM:
            return self._leaders_tree(pos, head, group)
        return self._leaders_pairs(pos, head, group)

    def _leaders_tree(self, pos, head, group):
        n = len(pos)
        lim = self.config.intersubjective_distance
        shifted = pos.copy()
        if group is not None:  # groups far apart: no neighbour within range crosses groups
            shifted[:, 0] += (group - group.min()) * (4.0 * lim + np.ptp(pos[:, 0]))
        k = min(TREE_K + 1, n)
        dist, idx = cKDTree(shifted).query(shifted, k=k, distance_upper_bound=lim)
        dist, idx = dist[:, 1:], idx[:, 1:]  # drop each vehicle itself
        found = np.isfinite(dist)
        j = np.where(found, idx, 0)
        d = pos[j] - pos[:, None, :]
        rx = d[..., 0] * head[:, None, 0] + d[..., 1] * head[:, None, 1]
        ahead = found & (rx > 0.0)
        first = np.argmax(ahead, axis=1)
        rows = np.arange(n)
        has = ahead[rows, first]
        leader = np.where(has, j[rows, first], -1)
        r_x = np.where(has, rx[rows, first], 0.0)
        unsure = np.flatnonzero(~has & found[:, -1])  # all neighbours in range, none ahead
        if k < n and len(unsure):
            d = pos[None, :, :] - pos[unsure, None, :]  # those rows against every vehicle
            rx_all = d[..., 0] * head[unsure, None, 0] + d[..., 1] * head[unsure, None, 1]
            r2 = d[..., 0] ** 2 + d[..., 1] ** 2
            ok = (rx_all > 0.0) & (r2 <= lim * lim)
            if group is not None:
                ok &= group[None, :] == group[unsure, None]
            r2 = np.where(ok, r2, np.inf)
            best = np.argmin(r2, axis=1)
            sel = np.isfinite(r2[np.arange(len(unsure)), best])
            leader[unsure] = np.where(sel, best, -1)
            r_x[unsure] = np.where(sel, rx_all[np.arange(len(unsure)), best], 0.0)
        return leader, r_x

    def _leaders_pairs(self, pos, head, group):
        n = len(pos)
        if group is None:
            members = np.arange(n)[None, :]
        else:
            order = np.argsort(group, kind="stable")
            g = group[order]
            starts = np.flatnonzero(np.r_[True, g[1:] != g[:-1]])
            counts = np.diff(np.r_[starts, n])
            width = int(counts.max())
            col = np.arange(n) - np.repeat(starts, counts)
            members = np.full((len(starts), width), -1, int)
            members[np.repeat(np.arange(len(starts)), counts), col] = order
        valid = members >= 0
        m = np.where(valid, members, 0)
        p, h = pos[m], head[m]  # (G, w, 2)
        d = p[:, None, :, :] - p[:, :, None, :]  # d[g, i, j] = r_j - r_i
        rx = d[..., 0] * h[:, :, None, 0] + d[..., 1] * h[:, :, None, 1]
        r2 = d[..., 0] ** 2 + d[..., 1] ** 2
        lim = self.config.intersubjective_distance
        ok = (rx > 0.0) & (r2 <= lim * lim) & valid[:, None, :]
        r2 = np.where(ok, r2, np.inf)
        j = np.argmin(r2, axis=2)  # (G, w)
        best = np.take_along_axis(r2, j[..., None], axis=2)[..., 0]
        best_rx = np.take_along_axis(rx, j[..., None], axis=2)[..., 0]
        has = np.isfinite(best) & valid
        leader = np.full(n, -1, int)
        r_x = np.zeros(n)
        leader[m[has]] = np.take_along_axis(m, j, axis=1)[has]
        r_x[m[has]] = best_rx[has]
        return leader, r_x

    def step(self, pos: np.ndarray, head: np.ndarray, speed: np.ndarray, stage: np.ndarray,
             last_u: np.ndarray, group: np.ndarray | None = None) -> StepResult:
        """One control tick of every vehicle: updates ``stage`` and ``last_u`` in place.
        ``group`` (optional, (n,) ints) batches independent corridors (see :meth:`leaders`)."""
        n = len(pos)
        rows = np.arange(n)
        normal = np.column_stack([-head[:, 1], head[:, 0]])
        rel = self.xy[None, :, :] - pos[:, None, :]
        a = np.einsum("nmk,nk->nm", rel, head)  # = v tau
        c = np.einsum("nmk,nk->nm", rel, normal)
        leader, r_x = self.leaders(pos, head, group)
        has = leader >= 0
        switched = np.zeros(n, bool)
        reasons = np.full(n, "", dtype=object)
        # rule 1: leader present at the head of a plan
        if self.leader_head >= 0:
            go = (stage == self.default_head) & has
            back = (stage == self.leader_head) & ~has
            stage[go], stage[back] = self.leader_head, self.default_head
            switched |= go | back
            reasons[go], reasons[back] = "leader", "no_leader"
        nxt = self.next[stage]
        law = self.law[stage]
        # rule 2: collision course while following
        reach = speed * self.config.horizon_s
        hits = (a > 0.0) & (a <= reach[:, None]) & (np.abs(c) < self.config.safety_radius)
        coll = (law == U_F) & (nxt >= 0) & hits.any(axis=1)
        if coll.any() and (self.avoid_stage >= 0).any():  # the first feature hit, as a
            target = self.avoid_stage[np.argmax(hits, axis=1)]  # Supervisor looks for it
            nxt = np.where(coll & (target >= 0), target, nxt)
        # rule 3: nearest feature along x_f, or the end of a circle
        ref = np.where(law == U_F, np.where(has, r_x, np.nan), np.abs(a[rows, self.lm1[stage]]))
        new = self.new_mask[stage]
        dmin = np.where(new, np.abs(a), np.inf).min(axis=1)
        nearer = (law != U_C) & (nxt >= 0) & ~coll & (dmin < ref)
        done = (law == U_C) & (nxt >= 0) & self._circle_done(a, c, stage, nxt)
        move = coll | nearer | done
        reasons[coll], reasons[nearer], reasons[done] = "collision", "nearer", "circle_done"
        stage[move] = nxt[move]
        switched |= move
        # the active law
        law = self.law[stage]
        side = self.side[stage]
        u = last_u.copy()
        i1, i2 = self.lm1[stage], self.lm2[stage]
        a1, c1, a2, c2 = a[rows, i1], c[rows, i1], a[rows, i2], c[rows, i2]
        circ = law == U_C
        if circ.any():
            u[circ] = self._circling(a1[circ], c1[circ], side[circ], u[circ])
        dist = law == U_D
        if dist.any():
            u[dist] = self._distance(a1[dist], c1[dist], a2[dist], c2[dist], side[dist], u[dist])
        fol = (law == U_F) & has
        if fol.any():
            xl = head[leader[fol]]
            u[fol] = self.config.following_gain * np.einsum("nk,nk->n", xl, normal[fol])
        last_u[:] = u
        return StepResult(u, leader, switched, reasons)

    def _circle_done(self, a, c, stage, nxt) -> np.ndarray:
        rows = np.arange(len(stage))
        ok_next = nxt >= 0
        nx = np.where(ok_next, nxt, 0)
        i0 = self.lm1[stage]
        abeam = np.abs(np.arctan2(c[rows, i0], a[rows, i0])) >= math.pi / 2 - self.limit
        side = self.side[stage]
        j1, j2 = self.lm1[nx], self.lm2[nx]
        a1, c1, a2, c2 = a[rows, j1], c[rows, j1], a[rows, j2], c[rows, j2]
        psi = np.arctan2(c2 - c1, a2 - a1)
        distinct = np.hypot(a2 - a1, c2 - c1) >= 1e-9
        to_chord = distinct & (a2 > 0.0) & (side * psi <= self.limit)
        to_circle = (a1 > 0.0) & (side * np.arctan2(c1, a1) <= self.limit)
        nlaw = self.law[nx]
        return ok_next & abeam & np.where(nlaw == U_D, to_chord, to_circle)

    def _circling(self, a, c, side, held):
        law = self.circling
        rho = np.hypot(a, c)
        ready = rho > 1e-9
        eps = wrap_angles(np.arctan2(c, a) - side * math.pi / 2)
        u = (side / law.radius + law.k_eta * eps
             + law.k_rho * side * (1.0 / law.radius - 1.0 / np.where(ready, rho, 1.0)))
        return np.where(ready, u, held)

    def _distance(self, a1, c1, a2, c2, side, held):
        law = self.distance
        span = np.hypot(a2 - a1, c2 - c1)
        ready = span >= 1e-9
        psi = np.arctan2(c2 - c1, a2 - a1)
        e = (a2 * c1 - a1 * c2) / np.where(ready, span, 1.0)
        u = law.k_psi * np.sin(psi) + law.k_e * (e - side * law.offset)
        return np.where(ready, u, held)
