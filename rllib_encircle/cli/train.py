"""``encircle train``: train the shared policy with PPO under Ray Tune (the options and the run live in
:mod:`rllib_encircle.training.command`; Ray is imported only when training starts)."""

from __future__ import annotations

import argparse
from typing import Any

from rllib_encircle.training.command import add_train_arguments, run_from_args


def register(sub: argparse._SubParsersAction[Any]) -> argparse.ArgumentParser:
    """Add ``encircle train`` to the subcommands ``sub``."""
    tr = sub.add_parser(
        "train",
        help="train the shared GAT+LSTM policy with PPO and write checkpoints",
        description=(
            "Train the shared policy with PPO under Ray Tune on a curriculum of tasks (--config "
            "tune_configs/NAME.yaml), or on one task described by the options. 2 env runners at 0.5 CPU by "
            "default fit a 2-core laptop. Each update prints the stage, env steps, success, mean per-step "
            "reward, episode length and throughput. The run folder gets config.json and Tune's state; its "
            "trial folder result.json, checkpoints (stage included), stages/ (the module of every passed "
            "stage), final_test.json and recorded episodes. --resume continues a killed run. Read a run with "
            "'encircle results RUN_DIR' and 'encircle plot RUN_DIR'."
        ),
    )
    add_train_arguments(tr)
    tr.set_defaults(run=run_from_args, subparser=tr)
    return tr
