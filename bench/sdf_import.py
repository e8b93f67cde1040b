"""Benchmark: import the test SDF wall corridors and compare their maps with the SDF poses.

Run from the repo root:  .venv/bin/python bench/sdf_import.py

Writes the straight corridor and the L of ``tests/test_sdf_import.py`` (3 x 0.15 x 2.5 m wall
boxes; the L nested in a yawed building model), imports each with ``loomlab world import``,
loads the world file and prints ONE line of JSON:
- ``straight_corner_err_max_m``, ``l_corner_err_max_m``: the largest distance between a
  loaded footprint corner and the corner computed from the SDF pose by plain trigonometry
  (target <= 0.01 m);
- ``straight_walls``, ``l_walls``: walls converted (of 14 and 13);
- ``import_s``: median time of one import plus load over 5 repeats (straight corridor);
- ``straight_start_mean_y_m``: the derived mean entry point's y (the centre line is y = 0).
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

_HERE = Path(__file__).resolve().parent  # bench/trials.py would shadow the trials package
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent / "tests"))

from test_sdf_import import corners, hausdorff, l_shaped, l_start_goal, straight  # noqa: E402

from trials.cli.main import main  # noqa: E402
from worlds.geometry import WorldGeometry  # noqa: E402
from worlds.loader import load_world  # noqa: E402


def run(folder: Path, name: str, text: str, *extra: str):
    src = folder / f"{name}.world"
    src.write_text(text)
    out = folder / f"{name}.toml"
    if main(["world", "import", str(src), "--out", str(out), *extra]) != 0:
        raise SystemExit(f"import of {name} failed")
    return load_world(out)


def worst(world, walls) -> float:
    fps = {f.id: f.polygons[0] for f in WorldGeometry(world).solid_footprints}
    return max(hausdorff(fps[n], corners(*v)) for n, v in walls.items())


def main_bench() -> dict[str, float]:
    import contextlib
    import io

    folder = Path(tempfile.mkdtemp(prefix="loomlab-sdf-"))
    s_text, s_walls = straight()
    l_text, l_walls = l_shaped()
    with contextlib.redirect_stdout(io.StringIO()):
        sw = run(folder, "straight", s_text)
        lw = run(folder, "l", l_text, *l_start_goal())
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            run(folder, "straight", s_text)
            times.append(time.perf_counter() - t0)
    return {
        "straight_corner_err_max_m": worst(sw, s_walls),
        "l_corner_err_max_m": worst(lw, l_walls),
        "straight_walls": len(sw.solids),
        "l_walls": len(lw.solids),
        "import_s": statistics.median(times),
        "straight_start_mean_y_m": sw.start.mean[1],
    }


if __name__ == "__main__":
    print(json.dumps(main_bench()))
