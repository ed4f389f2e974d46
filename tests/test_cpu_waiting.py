"""How torch's threads wait: passive in every process, spinning where a training learns (cpu_waiting).

Each case runs in a fresh interpreter, because the choice must be made before torch is imported and the
test process has imported it long ago. The environment of each is the test's without the two variables,
plus what the case sets, so a developer's own setting cannot leak in.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from rllib_encircle.cpu_waiting import TRAINING_SPIN_COUNT, WAIT_VARIABLES


def run_python(code: str, **env_vars: str) -> dict:
    """Run ``code`` in a fresh interpreter; it must print one JSON object as its last line."""
    env = {k: v for k, v in os.environ.items() if k not in WAIT_VARIABLES}
    env.update(env_vars)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=180)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


STATE = "json.dumps({k: os.environ.get(k) for k in ('OMP_WAIT_POLICY', 'GOMP_SPINCOUNT')})"


def test_a_process_that_learns_spins_and_its_children_inherit_it() -> None:
    code = (
        "import json, os, subprocess, sys\n"
        "from rllib_encircle import cpu_waiting\n"
        "before = " + STATE + "\n"
        "spun = cpu_waiting.spin_in_this_process()\n"
        "import torch\n"
        "child = subprocess.run([sys.executable, '-c', 'import os; print(os.environ.get(\"GOMP_SPINCOUNT\"))'],"
        " capture_output=True, text=True).stdout.strip()\n"
        "print(json.dumps({'before': json.loads(before), 'spun': spun, 'after': json.loads(" + STATE + "),"
        " 'child': child, 'again': cpu_waiting.spin_in_this_process()}))"
    )
    out = run_python(code)
    assert out["before"] == {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": None}, "passive by default"
    assert out["spun"] is True
    assert out["after"] == {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": TRAINING_SPIN_COUNT}
    assert out["child"] == TRAINING_SPIN_COUNT
    assert out["again"] is False, "torch is loaded now: a second call cannot take effect and says so"


@pytest.mark.parametrize("given", [{"GOMP_SPINCOUNT": "5"}, {"OMP_WAIT_POLICY": "ACTIVE"}])
def test_a_waiting_policy_the_user_set_is_left_alone(given: dict[str, str]) -> None:
    code = (
        "import json, os\n"
        "from rllib_encircle import cpu_waiting\n"
        "print(json.dumps({'spun': cpu_waiting.spin_in_this_process(), 'workers': cpu_waiting.training_worker_env(),"
        " 'state': json.loads(" + STATE + ")}))"
    )
    out = run_python(code, **given)
    assert out["spun"] is False and out["workers"] == {}
    expected = {"OMP_WAIT_POLICY": given.get("OMP_WAIT_POLICY"), "GOMP_SPINCOUNT": given.get("GOMP_SPINCOUNT")}
    if "OMP_WAIT_POLICY" not in given:
        expected["OMP_WAIT_POLICY"] = "PASSIVE"  # the package still waits passively where the user set nothing
    assert out["state"] == expected


def test_spinning_is_refused_once_torch_is_loaded() -> None:
    code = (
        "import json, os, torch\n"
        "from rllib_encircle import cpu_waiting\n"
        "print(json.dumps({'spun': cpu_waiting.spin_in_this_process(), 'state': json.loads(" + STATE + ")}))"
    )
    out = run_python(code)
    assert out == {"spun": False, "state": {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": None}}


@pytest.mark.parametrize(
    ("argv", "spins"),
    [
        (["eval", "--policy", "random", "--episodes", "1", "--robots", "2"], False),
        (["train", "--resume", "/nonexistent/run"], True),
        (["imitate", "--init", "/nonexistent/module", "--out", "/nonexistent/out"], True),
    ],
    ids=["eval", "train", "imitate"],
)
def test_encircle_train_and_imitate_spin_and_eval_does_not(argv: list[str], spins: bool) -> None:
    # train and imitate stop at a user error after they have chosen how to wait; eval runs one episode.
    code = (
        "import contextlib, io, json, os\n"
        "from rllib_encircle import cli\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
        "    try:\n"
        f"        rc = cli.main({argv!r})\n"
        "    except SystemExit as stop:  # a user error: one line and a non-zero status\n"
        "        rc = stop.code\n"
        "print(json.dumps({'rc': rc, 'state': json.loads(" + STATE + ")}))"
    )
    out = run_python(code)
    assert (out["rc"] == 0) is (not spins), "eval succeeds; the others stop at their bad path"
    assert out["state"] == {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": TRAINING_SPIN_COUNT if spins else None}


def test_the_ray_workers_of_a_training_spin() -> None:
    # The Tune trial that learns is a Ray worker: tune_run starts Ray with the training's worker env.
    code = (
        "import json, os, ray\n"
        "from rllib_encircle.training import tune_run\n"
        "started = tune_run._init_ray(None)\n"
        "@ray.remote(num_cpus=0)\n"
        "def waiting():\n"
        "    return " + STATE + "\n"
        "try:\n"
        "    out = {'started': started, 'worker': json.loads(ray.get(waiting.remote()))}\n"
        "finally:\n"
        "    ray.shutdown()\n"
        "print(json.dumps(out))"
    )
    out = run_python(code)
    assert out == {"started": True, "worker": {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": TRAINING_SPIN_COUNT}}
