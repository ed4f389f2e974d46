"""``encircle bench``: each benchmark measures what it names, writes its figures, and refuses bad options in
one line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from rllib_encircle.bench import model as model_bench
from rllib_encircle.bench import train as train_bench
from rllib_encircle.bench import waiting as waiting_bench
from tests.test_results_tool import run_cli


def test_spread_and_gathered_batches_differ_as_named() -> None:
    spread = model_bench.batch_shape(model_bench.make_batch("spread", model_bench.DEFAULT_CHECKPOINT))
    gathered = model_bench.batch_shape(model_bench.make_batch("gathered", model_bench.DEFAULT_CHECKPOINT))
    # Random steps split the team into small groups (many distinct views, half of their rows padding);
    # the trained team hears itself whole (about one view per world, every row real).
    assert spread["views_per_observation"] > 0.25 and spread["real_row_share"] < 0.75, spread
    assert gathered["views_per_observation"] < 0.2 and gathered["real_row_share"] > 0.9, gathered


def test_bench_model_times_each_variant_and_writes_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench.json"
    argv = ["bench", "model", "--batches", "spread", "--minibatches", "1", "--rounds", "1", "--json", out]
    done = run_cli(capsys, *argv)
    assert done.returncode == 0, done.stderr
    (row,) = json.loads(out.read_text())["rows"]
    assert set(row["ms_per_minibatch"]) == set(model_bench.VARIANTS)
    assert all(math.isfinite(ms) and ms > 0.0 for ms in row["ms_per_minibatch"].values()), row
    assert f"spread: paper / fast = {row['ms_per_minibatch']['paper'] / row['ms_per_minibatch']['fast']:.2f}x" in (
        done.stdout
    )


def test_each_waiting_worker_runs_under_its_modes_settings_and_times_real_minibatches() -> None:
    spinning, passive = waiting_bench.run_row(["spin2", "passive1"], minibatches=2, warmup=1)  # two at once
    assert spinning["waiting"] == {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": "300000"}
    assert passive["waiting"] == {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": None}
    assert (spinning["threads"], passive["threads"]) == (2, 1)
    for out in (spinning, passive):
        assert math.isfinite(out["ms_per_minibatch"]) and out["ms_per_minibatch"] > 0.0, out


def test_bench_env_measures_every_setting(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "env.json"
    done = run_cli(capsys, "bench", "env", "--seconds", "0.02", "--worlds", "1", "4", "--robots", "3", "--json", out)
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    rows = {(r["name"], r["worlds"]): r for r in data["results"]}
    assert {("core EncircleWorld", 1), ("core EncircleWorld", 4), ("PettingZoo encircle_v0", 1)} <= rows.keys()
    core = rows[("core EncircleWorld", 4)]
    assert core["agents"] == 3 and core["agent_steps"] == 3 * 4 * core["calls"] and core["agent_steps_per_s"] > 0
    assert "core EncircleWorld" in done.stdout and data["robots"] == 3


def test_bench_train_without_mpe2_is_a_one_line_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(train_bench, "mpe2_missing", lambda: True)
    done = run_cli(capsys, "bench", "train", "--iterations", "1")
    assert done.returncode == 2 and done.stdout == "", done
    line = done.stderr.strip().splitlines()[-1]
    assert "setup c needs mpe2" in line and "rllib-encircle[bench]" in line and "Traceback" not in done.stderr
    assert train_bench.needs_mpe2(["a", "c"]) and not train_bench.needs_mpe2(["a", "b"])


def test_bench_train_measures_the_three_setups_and_their_ratios(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "train.json"
    argv = ["bench", "train", "--train-batch", "128", "--iterations", "1", "--warmup", "0", "--sample-rounds", "1"]
    done = run_cli(capsys, *argv, "--json", out)
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    rows = {r["setup"]: r for r in data["results"]}
    assert set(rows) == {"a", "b", "c"} and data["ppo"]["train_batch_size_per_learner"] == 128
    for row in rows.values():
        # every setup sampled and trained real steps of 8 agents
        assert row["sample_agent_steps"] >= 8 * 128 and row["agent_steps"] >= 8 * 128, row
        assert row["learn_seconds"] > 0 and math.isfinite(row["agent_steps_per_s"]), row
    assert {(r["of"], r["over"], r["what"]) for r in data["ratios"]} == set(train_bench.GOALS)
    for r in data["ratios"]:
        assert f"{r['of']} / {r['over']} {r['what']}:" in done.stdout


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["model", "--checkpoint", "no/such/dir"], "argument --checkpoint"),
        (["model", "--json", "/proc/x/model.json"], "argument --json: cannot write"),
        (["waiting", "--minibatches", "0"], "argument --minibatches"),
        (["env", "--seconds", "0"], "argument --seconds"),
        (["train", "--setups", "t", "--iterations", "1"], "argument --setups: invalid choice: 't'"),
        (["train", "--train-batch", "8"], "argument --train-batch"),
        (["train", "--num-envs-per-env-runner", "0"], "argument --num-envs-per-env-runner"),
    ],
)
def test_bad_options_are_one_line_errors(argv: list[str], words: str, capsys: pytest.CaptureFixture[str]) -> None:
    done = run_cli(capsys, "bench", *argv)
    assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert done.stdout == ""
