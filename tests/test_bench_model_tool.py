"""``tools/bench_model.py``: its batches have the shapes it names them for, and it times every variant."""

from __future__ import annotations

import json
import math
import subprocess
import sys

from tests.test_curriculum_tools import ROOT, load_tool

tool = load_tool("bench_model")


def test_spread_and_gathered_batches_differ_as_named() -> None:
    spread = tool.batch_shape(tool.make_batch("spread", tool.DEFAULT_CHECKPOINT))
    gathered = tool.batch_shape(tool.make_batch("gathered", tool.DEFAULT_CHECKPOINT))
    # Random steps split the team into small groups (many distinct views, half of their rows padding);
    # the trained team hears itself whole (about one view per world, every row real).
    assert spread["views_per_observation"] > 0.25 and spread["real_row_share"] < 0.75, spread
    assert gathered["views_per_observation"] < 0.2 and gathered["real_row_share"] > 0.9, gathered


def test_main_times_each_variant_and_writes_json(tmp_path) -> None:
    out = tmp_path / "bench.json"
    argv = ["--batches", "spread", "--minibatches", "1", "--rounds", "1", "--json", str(out)]
    assert tool.main(argv) == 0
    payload = json.loads(out.read_text())
    (row,) = payload["rows"]
    assert set(row["ms_per_minibatch"]) == set(tool.VARIANTS)
    assert all(math.isfinite(ms) and ms > 0.0 for ms in row["ms_per_minibatch"].values()), row


def test_a_missing_checkpoint_is_a_one_line_error() -> None:
    script = str(ROOT / "tools" / "bench_model.py")
    bad = subprocess.run(
        [sys.executable, script, "--checkpoint", "no/such/dir"], capture_output=True, text=True, cwd=ROOT
    )
    assert bad.returncode == 2 and "--checkpoint" in bad.stderr and "Traceback" not in bad.stderr
