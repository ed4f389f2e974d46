"""The robot's pieces as ONNX graphs, and ``OnnxPieces``, which runs them in ONNX Runtime.

``export_onnx(policy, folder)`` writes (H = hidden, W = key width, S = obstacle slots, J = neighbours heard,
dynamic, at least 1):

- ``encode.onnx``: target (1, 4), robot (1, 5), obstacles (1, S, 4), obstacle_mask (1, S) → s, h, e, query, key;
- ``round_k.onnx``: h (1, H), query (1, W), heard_e (1, J, H), heard_key (1, J, W), heard_mask (1, J) → h_next,
  e, query_next, key;
- ``decide.onnx``: s, h, query, heard_e, heard_key, heard_mask (and, for a module with ``nearby_hidden``, near
  (1, S_nb, 4) and near_mask (1, S_nb), the nearby robots of round 1's broadcasts) → logits (1, n_actions);

one ``round_k.onnx`` per round k = 1 … K-1 (a module whose rounds share one layer has one ``round.onnx`` used for
every round), and ``robot.json``, the manifest: the order of the calls, the sizes, the message layout and the
module's config. A robot's step is ``encode``, then for each round: broadcast (e, key), gather what it heard,
``round`` (or ``decide`` in the last). Needs the ``export`` extra (onnx, onnxscript, onnxruntime).
"""

from __future__ import annotations

import json
import logging
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from rllib_encircle.onboard.robot_policy import RobotPolicy

MANIFEST = "robot.json"
FORMAT = "rllib-encircle-robot-onnx/1"
ENCODE_INPUTS = ("target", "robot", "obstacles", "obstacle_mask")
HEARD = ("heard_e", "heard_key", "heard_mask")
ROUND_INPUTS = ("h", "query", *HEARD)
DECIDE_INPUTS = ("s", "h", "query", *HEARD)
NEARBY_INPUTS = ("near", "near_mask")
BROADCAST = ("e", "query", "key")
ROUND_OUTPUTS = ("h_next", "e", "query_next", "key")
"""A round's outputs: ONNX names must differ from the inputs (h and query go in and come out)."""


class _Encode(nn.Module):
    def __init__(self, policy: RobotPolicy) -> None:
        super().__init__()
        self.policy = policy

    def forward(
        self, target: torch.Tensor, robot: torch.Tensor, obstacles: torch.Tensor, obstacle_mask: torch.Tensor
    ) -> tuple[torch.Tensor, ...]:
        return self.policy.encode(target, robot, obstacles, obstacle_mask)


class _Round(nn.Module):
    def __init__(self, policy: RobotPolicy, k: int) -> None:
        super().__init__()
        self.policy, self.k = policy, k

    def forward(
        self,
        h: torch.Tensor,
        query: torch.Tensor,
        heard_e: torch.Tensor,
        heard_key: torch.Tensor,
        heard_mask: torch.Tensor,
    ) -> tuple[torch.Tensor, ...]:
        return self.policy.round(self.k, h, query, heard_e, heard_key, heard_mask)


class _Decide(nn.Module):
    def __init__(self, policy: RobotPolicy) -> None:
        super().__init__()
        self.policy = policy

    def forward(
        self,
        s: torch.Tensor,
        h: torch.Tensor,
        query: torch.Tensor,
        heard_e: torch.Tensor,
        heard_key: torch.Tensor,
        heard_mask: torch.Tensor,
        near: torch.Tensor | None = None,
        near_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        return self.policy.decide(s, h, query, heard_e, heard_key, heard_mask, near, near_mask)


def round_files(rounds: int, shared: bool) -> list[str]:
    """The graph file of each round k = 1 … K-1 (the K-th is ``decide.onnx``)."""
    return ["round.onnx" if shared else f"round_{k}.onnx" for k in range(1, rounds)]


def export_onnx(policy: RobotPolicy, folder: str | Path, obstacle_slots: int = 8, source: str = "") -> dict[str, Any]:
    """Write ``policy``'s pieces and the manifest into ``folder`` (created); returns the manifest.

    Args:
        policy: the robot pieces (float32).
        folder: where the files go.
        obstacle_slots: S, the obstacles one robot feeds its LSTM (its nearest S; the graphs unroll S steps).
        source: where the module came from, for the manifest.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    policy = policy.float().eval()
    hid, width, s_width = policy.hidden, policy.key_width, policy.config.process_hidden
    j = torch.export.Dim("neighbours", min=1, max=4096)
    heard_example = (torch.zeros(1, 3, hid), torch.zeros(1, 3, width), torch.ones(1, 3))
    heard_shapes = ({1: j}, {1: j}, {1: j})
    encode_example = (
        torch.zeros(1, 4),
        torch.zeros(1, 5),
        torch.zeros(1, obstacle_slots, 4),
        torch.zeros(1, obstacle_slots),
    )
    own = (torch.zeros(1, hid), torch.zeros(1, width))
    nearby_slots = policy.nearby_slots
    nearby_example = (torch.zeros(1, nearby_slots, 4), torch.ones(1, nearby_slots)) if nearby_slots else ()
    decide_inputs = (*DECIDE_INPUTS, *NEARBY_INPUTS) if nearby_slots else DECIDE_INPUTS
    graphs: list[tuple[str, nn.Module, tuple[torch.Tensor, ...], tuple[str, ...], tuple[str, ...], Any]] = [
        ("encode.onnx", _Encode(policy), encode_example, ENCODE_INPUTS, ("s", "h", *BROADCAST), None),
        (
            "decide.onnx",
            _Decide(policy),
            (torch.zeros(1, s_width), *own, *heard_example, *nearby_example),
            decide_inputs,
            ("logits",),
            ({}, {}, {}, *heard_shapes, *([{}, {}] if nearby_slots else [])),
        ),
    ]
    files = round_files(policy.rounds, policy.gacm.shared)
    first_round = {name: files.index(name) + 1 for name in files}  # a shared round.onnx is exported once
    for name, k in first_round.items():
        graphs.append(
            (name, _Round(policy, k), (*own, *heard_example), ROUND_INPUTS, ROUND_OUTPUTS, ({}, {}, *heard_shapes))
        )
    for name, graph, example, inputs, outputs, dynamic in graphs:
        exporter_log = logging.getLogger("torch.onnx")
        level = exporter_log.level
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the exporter's notes on its own internals (and on torchvision)
            exporter_log.setLevel(logging.ERROR)
            torch.onnx.export(
                graph, example, str(folder / name), input_names=list(inputs), output_names=list(outputs),
                dynamic_shapes=dynamic, dynamo=True, verbose=False, optimize=True, external_data=False,
            )  # fmt: skip
            exporter_log.setLevel(level)
    manifest = {
        "format": FORMAT,
        "source": source,
        "rounds": policy.rounds,
        "hidden": hid,
        "key_width": width,
        "process_hidden": s_width,
        "n_actions": policy.n_actions,
        "obstacle_slots": obstacle_slots,
        "nearby_slots": nearby_slots,
        "encode": "encode.onnx",
        "round_files": files,
        "decide": "decide.onnx",
        "message": {"e": hid, "key": width},
        "model_config": policy.config.to_dict(),
        "protocol": (
            "each step: encode(own sensing) -> (s, h, e, query, key); broadcast (e, key); for k = 1 .. K-1: "
            "round_files[k-1](h, query, heard e/key/mask) -> (h_next, e, query_next, key), broadcast (e, key); then "
            "decide(s, h, query, heard[, near, near_mask]) -> logits; action = argmax(logits). near/near_mask "
            "(nearby_slots > 0 only): the robots heard in round 1, nearest first, as [v_k - v, (p_k - p) * "
            "model_config.obstacle_position_scale], each broadcast carrying its sender's [v_x, v_y, p_x, p_y]"
        ),
    }
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return manifest


class OnnxPieces:
    """The exported graphs in ONNX Runtime, one thread each, behind ``onboard.robot.RobotPieces``.

    A robot that sees more than the graphs' S obstacle slots feeds its nearest S.
    """

    def __init__(self, folder: str | Path, threads: int = 1) -> None:
        """Open ``folder`` (written by :func:`export_onnx`).

        Raises:
            ValueError: no manifest, another format, or a missing graph file (the message names it).
        """
        import onnxruntime as ort  # the optional ``export`` extra; a robot needs only this one package

        folder = Path(folder)
        try:
            manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise ValueError(f"{folder / MANIFEST}: not a readable robot manifest ({err})") from None
        if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
            raise ValueError(f"{folder / MANIFEST}: format is not {FORMAT!r}")
        self.manifest = manifest
        self.rounds = int(manifest["rounds"])
        self.n_actions = int(manifest["n_actions"])
        self.obstacle_slots = int(manifest["obstacle_slots"])
        self.nearby_slots = int(manifest.get("nearby_slots", 0))  # graphs exported before it have none
        self.position_scale = float(manifest["model_config"].get("obstacle_position_scale", 1.0))
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = threads
        options.log_severity_level = 3

        opened: dict[str, Any] = {}

        def session(name: str) -> Any:  # one session per file: shared rounds share one
            path = folder / name
            if not path.is_file():
                raise ValueError(f"{path}: graph file missing (the manifest names it)")
            if name not in opened:
                opened[name] = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
            return opened[name]

        self._encode = session(manifest["encode"])
        self._rounds = [session(name) for name in manifest["round_files"]]
        self._decide = session(manifest["decide"])

    def encode(
        self, target: np.ndarray, robot: np.ndarray, obstacles: np.ndarray, obstacle_mask: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """(s, h, e, query, key); the obstacles are padded (or cut) to the graph's S nearest slots."""
        slots = self.obstacle_slots
        padded = np.zeros((1, slots, obstacles.shape[-1]), np.float32)
        mask = np.zeros((1, slots), np.float32)
        m = min(obstacles.shape[1], slots)
        padded[:, :m], mask[:, :m] = obstacles[:, :m], obstacle_mask[:, :m]
        feed = dict(zip(ENCODE_INPUTS, (target, robot, padded, mask), strict=True))
        return tuple(self._encode.run(None, feed))

    def round(self, k: int, h: np.ndarray, query: np.ndarray, heard: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        """(h, e, query, key) of round k (1-based)."""
        return tuple(self._rounds[k - 1].run(None, dict(zip(ROUND_INPUTS, (h, query, *heard), strict=True))))

    def decide(
        self,
        s: np.ndarray,
        h: np.ndarray,
        query: np.ndarray,
        heard: tuple[np.ndarray, ...],
        nearby: tuple[np.ndarray, np.ndarray] | None,
    ) -> np.ndarray:
        """(1, n_actions) logits."""
        names = (*DECIDE_INPUTS, *NEARBY_INPUTS) if self.nearby_slots else DECIDE_INPUTS
        values = (s, h, query, *heard, *(nearby or ()))
        return self._decide.run(None, dict(zip(names, values, strict=True)))[0]
