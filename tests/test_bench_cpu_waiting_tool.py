"""``tools/bench_cpu_waiting.py``: each row's worker processes run under the waiting they are named for."""

from __future__ import annotations

import math
import subprocess
import sys

from tests.test_curriculum_tools import ROOT, load_tool

tool = load_tool("bench_cpu_waiting")


def test_each_worker_runs_under_its_modes_settings_and_times_real_minibatches() -> None:
    spinning, passive = tool.run_row(["spin2", "passive1"], minibatches=2, warmup=1)  # two processes at once
    assert spinning["waiting"] == {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": "300000"}
    assert passive["waiting"] == {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": None}
    assert (spinning["threads"], passive["threads"]) == (2, 1)
    for out in (spinning, passive):
        assert math.isfinite(out["ms_per_minibatch"]) and out["ms_per_minibatch"] > 0.0, out


def test_a_bad_count_is_a_one_line_error() -> None:
    script = str(ROOT / "tools" / "bench_cpu_waiting.py")
    bad = subprocess.run([sys.executable, script, "--minibatches", "0"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "--minibatches" in bad.stderr and "Traceback" not in bad.stderr
