"""The Ray backend on a local Ray with 2 CPUs: the same rows as the local backend for the same
configs (wall time, RTF and host aside), and a worker killed by SIGKILL is one failed row."""

from __future__ import annotations

import pytest
from batch_helpers import fault_configs

from trials.batch.runner import run_batch

ray = pytest.importorskip("ray", reason="Ray has no wheel for the Python in use")

VOLATILE = ("wall_s", "rtf", "host", "error")


def test_ray_gives_the_rows_of_the_local_backend(tmp_path) -> None:
    configs, labels = fault_configs()
    local = run_batch(configs, "local", workers=2, labels=labels, out=tmp_path / "local")
    remote = run_batch(configs, "ray", workers=2, labels=labels, out=tmp_path / "ray")
    assert not ray.is_initialized()  # the backend shut down the Ray it started
    strip = [{k: v for k, v in r.items() if k not in VOLATILE} for r in local.rows]
    assert [{k: v for k, v in r.items() if k not in VOLATILE} for r in remote.rows] == strip
    by_case = {r["case"]: r for r in remote.rows}
    assert "raised RuntimeError: controller failed on purpose" in by_case["raises"]["error"]
    assert by_case["sigkill"]["status"] == "failed"
    assert "ray worker died" in by_case["sigkill"]["error"]
    assert [r["status"] for r in remote.rows] == ["ok", "failed", "failed", "ok"]
    assert (tmp_path / "ray" / "trials.csv").read_text().count("\n") == 5
