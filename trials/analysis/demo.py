"""``loomlab demo``: a straight-flying leader and a follower steering with ``u_f``.

The follower starts behind and to the side of the leader with a different heading and steers
with the virtual-loom law ``u_f = -k sin α`` (eq. 6). Writes a figure in the style of the paper's
Fig. 8 (the synthesized pair with a straight leader: both paths, dots at the starts, thin lines
joining simultaneous positions) and prints the final relative heading ``α`` and virtual loom
``λ``.

The pair is integrated in fixed steps of :data:`DT_S` with the follower's curvature held over
each step (exact arcs), so each step turns the relative heading by ``-k v dt sin α``: near
``α = 0`` that is ``α ← (1 - k v dt) α``. The step follows the law (``α`` shrinks without
changing sign, as in the continuous law) while ``k v dt ≤ 1``; between 1 and 2 ``α`` flips sign
every step, and beyond 2 it grows (the step is unstable). :func:`max_gain` is the bound
``k ≤ 1 / (v dt)``: 100 1/m at 1 m/s.
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

import numpy as np

from contract.checks import check_number
from contract.files import atomic_path
from controllers.laws import Following
from robots.odometry import Pose2D
from trials.analysis.pairs import PairTrajectory, simulate_pair
from vision.geometry import pair_geometry, virtual_loom

log = logging.getLogger(__name__)

#: the demo's integration step, s
DT_S = 0.01


def max_gain(speed: float, dt: float = DT_S) -> float:
    """The largest gain ``k`` (1/m) the fixed-step integration follows at ``speed`` (m/s):
    ``k v dt ≤ 1`` (see the module docstring)."""
    return 1.0 / (speed * dt)


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``loomlab demo``."""
    parser.add_argument("--out", type=Path, default=Path("out/demo"),
                        help="output folder (default: out/demo)")
    parser.add_argument("--k", type=float, default=0.6,
                        help="gain k of u_f in 1/m (default 0.6); at most 1/(speed x 0.01 s), "
                             "100 at 1 m/s: the demo's fixed 0.01 s step turns the heading by "
                             "k v dt sin(alpha), which overshoots alpha = 0 beyond that and "
                             "diverges beyond twice it")
    parser.add_argument("--duration", type=float, default=14.0, help="seconds (default 14)")
    parser.add_argument("--speed", type=float, default=1.0, help="common speed in m/s")


def check_gain(k: float, speed: float) -> float:
    """``k`` when it is a positive gain the integration follows at ``speed`` (:func:`max_gain`),
    else a ``ValueError`` naming ``--k``, the bound and why."""
    check_number("--k", k, gt=0)
    top = max_gain(speed)
    if k > top:
        raise ValueError(
            f"--k {k:.10g} 1/m is above {top:.10g} 1/m, the largest gain the demo's "
            f"{DT_S:g} s step follows at {speed:g} m/s (k v dt <= 1; beyond it the heading "
            f"overshoots, beyond twice it the integration diverges)")
    return float(k)


def plot_pair(run: PairTrajectory, path: Path, *, every_s: float = 1.0,
              title: str = "") -> Path:
    """Draw a Fig. 8-style figure of a pair and save it as PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.6), dpi=120)
    step = max(1, int(round(every_s / (run.t[1] - run.t[0]))))
    for i in range(0, run.t.size, step):
        ax.plot([run.leader_position[i, 0], run.follower_position[i, 0]],
                [run.leader_position[i, 1], run.follower_position[i, 1]],
                color="black", lw=0.5)
    ax.plot(*run.leader_position.T, color="tab:red", lw=1.8, label="leader")
    ax.plot(*run.follower_position.T, color="tab:blue", lw=1.8, label="follower ($u_f$)")
    ax.plot(*run.leader_position[0], "o", color="tab:red", ms=7)
    ax.plot(*run.follower_position[0], "o", color="tab:blue", ms=7)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def _signed(value: float, places: int) -> str:
    """``value`` with its sign to ``places`` decimals; one that rounds to zero prints ``+0``."""
    return f"{round(value, places) + 0.0:+.{places}f}"


def run(args: argparse.Namespace) -> int:
    """Simulate, write ``following.png`` into ``args.out`` and print the final ``α`` and ``λ``."""
    if not (args.speed > 0 and args.duration > 0):
        raise ValueError("--speed and --duration must be > 0")
    check_gain(args.k, args.speed)
    law = Following(k=args.k)
    traj = simulate_pair(law, Pose2D(-3.0, 2.5, math.radians(-45.0)), Pose2D(0.0, 0.0, 0.0),
                         follower_speed=args.speed, leader_speed=args.speed,
                         duration=args.duration, dt=DT_S)
    g = pair_geometry(traj.follower_position[-1], traj.follower_heading[-1],
                      traj.leader_position[-1], traj.leader_heading[-1])
    lam = virtual_loom(g.r_x, g.alpha, args.speed)
    png = plot_pair(traj, Path(args.out) / "following.png",
                    title=f"Following with $u_f=-k\\sin\\alpha$, k = {args.k:g} 1/m")
    lines = [
        f"final alpha  = {_signed(math.degrees(g.alpha), 4)} deg",
        f"final lambda = {float(lam.value):+.3e} 1/s" + ("" if lam.valid else " (invalid)"),
        f"final r_x    = {g.r_x:.3f} m, r_y = {g.r_y:.3f} m",
        f"wrote {png}",
    ]
    print("\n".join(lines))  # noqa: T201 - command output
    log.debug("max |u_f| = %.3f 1/m", float(np.max(np.abs(traj.follower_curvature))))
    return 0
