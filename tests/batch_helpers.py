"""Configs shared by the batch tests: one trial that succeeds quickly, one that raises, one
whose worker is killed by SIGKILL, and one that times out."""

from __future__ import annotations

from pathlib import Path

from trials.sim.config import TrialConfig

FAULTS = Path(__file__).parent / "data" / "batch_faults.py"


def fault_configs() -> tuple[list[TrialConfig], list[dict]]:
    configs = [TrialConfig(scale=0.3, perception="truth", seed=8, render_frames=False),
               TrialConfig(scale=0.3, perception="truth", seed=2, timeout_s=1.0,
                           controller=f"{FAULTS}:raises", render_frames=False),
               TrialConfig(scale=0.3, perception="truth", seed=2, timeout_s=2.0,
                           controller=f"{FAULTS}:sigkill", render_frames=False),
               TrialConfig(scale=0.3, perception="truth", seed=2, timeout_s=1.0,
                           render_frames=False)]
    labels = [{"case": c, "seed": cfg.seed}
              for c, cfg in zip(("ok", "raises", "sigkill", "ok2"), configs, strict=True)]
    return configs, labels
