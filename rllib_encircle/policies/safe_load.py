"""Load an ``EncircleRLModule`` from an RLlib module checkpoint without running arbitrary pickled code.

RLlib stores a module as two Python pickles: ``class_and_ctor_args.pkl`` (the class, its spaces and its
``model_config``) and ``module_state.pkl`` (the weights as numpy arrays). ``pickle.load`` on a file
from an untrusted source can run any code, and RLlib's own ``RLModule.from_checkpoint`` does exactly
that. Here both files go through an unpickler that resolves only the names such a checkpoint needs
(numpy arrays and dtypes, numpy's RNG state inside gymnasium spaces, the three gymnasium space types,
``OrderedDict`` and our module class); anything else, e.g. ``os.system``, is refused before it is
called. The weights are then loaded with ``load_state_dict(strict=True)``, so a checkpoint of another
architecture fails loudly.

Only load checkpoints you trust all the same: RLlib's algorithm checkpoints (``algorithm_state.pkl``,
the learner's optimizer state) are plain pickles that ``Algorithm.from_checkpoint`` loads unrestricted.
"""

from __future__ import annotations

import io
import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np

CTOR_FILE = "class_and_ctor_args.pkl"
STATE_FILE = "module_state.pkl"
SIDECAR_FILES = ("metadata.json", "card.json")
"""JSON files a module dir may hold beside its pickles: RLlib's metadata, a shipped module's card."""

ALLOWED: frozenset[tuple[str, str]] = frozenset(
    {
        ("collections", "OrderedDict"),
        ("numpy", "dtype"),
        ("numpy", "ndarray"),
        ("numpy._core.multiarray", "scalar"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy._core.numeric", "_frombuffer"),
        ("numpy.core.multiarray", "scalar"),
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy.core.numeric", "_frombuffer"),
        ("numpy.random._pickle", "__generator_ctor"),
        ("numpy.random._pickle", "__bit_generator_ctor"),
        ("numpy.random._pcg64", "PCG64"),
        ("numpy.random.bit_generator", "SeedSequence"),
        ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
        ("gymnasium.spaces.box", "Box"),
        ("gymnasium.spaces.dict", "Dict"),
        ("gymnasium.spaces.discrete", "Discrete"),
        ("rllib_encircle.models.encircle_module", "EncircleRLModule"),
    }
)
"""(module, name) pairs a module checkpoint may reference; builtins are limited to plain containers."""
SAFE_BUILTINS = frozenset({"dict", "list", "tuple", "set", "frozenset", "int", "float", "bool", "str", "bytes"})


class CheckpointRefused(ValueError):
    """A checkpoint file references a name outside :data:`ALLOWED` (or is not a readable pickle)."""


class _RestrictedUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in ALLOWED or (module == "builtins" and name in SAFE_BUILTINS):
            return super().find_class(module, name)
        raise CheckpointRefused(f"refers to {module}.{name}, which a module checkpoint never needs")


def restricted_load(path: Path) -> Any:
    """Unpickle ``path`` resolving only :data:`ALLOWED` names.

    Raises:
        CheckpointRefused: another name, or a file that is not a pickle (the message names the file).
    """
    try:
        return _RestrictedUnpickler(io.BytesIO(path.read_bytes())).load()
    except CheckpointRefused as err:
        raise CheckpointRefused(f"{path}: {err}; not loading it") from None
    except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, IndexError, TypeError) as err:
        raise CheckpointRefused(f"{path} is not a readable module checkpoint file ({err})") from None


def check_sidecars(folder: Path) -> None:
    """Refuse a module dir whose JSON files (:data:`SIDECAR_FILES`, where present) are not JSON objects.

    Raises:
        CheckpointRefused: naming the file and what is wrong with it.
    """
    for name in SIDECAR_FILES:
        path = folder / name
        if not path.exists():
            continue
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as err:
            raise CheckpointRefused(f"{path} cannot be read ({err.strerror or err})") from None
        except ValueError as err:  # JSONDecodeError and UnicodeDecodeError
            raise CheckpointRefused(f"{path} is not valid JSON ({err}); the module dir is damaged") from None
        if not isinstance(data, dict):
            raise CheckpointRefused(f"{path} holds a {type(data).__name__}, not a JSON object")


def load_module(module_dir: str | Path) -> Any:
    """The ``EncircleRLModule`` of an RLlib module checkpoint dir, built and filled without free unpickling.

    Raises:
        CheckpointRefused: a file refers to anything but a module checkpoint's names, or holds another class.
        ValueError: the weights do not fit the architecture (missing or unexpected parameters, shapes).
    """
    # Lazy: torch and Ray (the module's base class) take seconds to import; the CLI imports this module.
    import torch

    from rllib_encircle.models.encircle_module import EncircleRLModule

    folder = Path(module_dir)
    check_sidecars(folder)
    info = restricted_load(folder / CTOR_FILE)
    if not isinstance(info, dict) or info.get("class") is not EncircleRLModule:
        got = info.get("class") if isinstance(info, dict) else type(info)
        raise CheckpointRefused(f"{folder / CTOR_FILE} holds {got!r}, not an EncircleRLModule")
    args, kwargs = info["ctor_args_and_kwargs"]
    module = EncircleRLModule(*args, **kwargs)
    state = restricted_load(folder / STATE_FILE)
    if not isinstance(state, dict):
        raise CheckpointRefused(f"{folder / STATE_FILE} holds a {type(state).__name__}, not a state dict")
    for key, value in state.items():
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "fiub":
            what = f"a {value.dtype} array" if isinstance(value, np.ndarray) else f"a {type(value).__name__}"
            raise CheckpointRefused(f"{folder / STATE_FILE}: {key!r} holds {what}, not an array of numbers")
    try:
        module.load_state_dict({k: torch.as_tensor(v) for k, v in state.items()}, strict=True)
    except RuntimeError as err:
        first = str(err).splitlines()[0]
        raise ValueError(f"{folder}: the weights do not fit EncircleRLModule ({first})") from None
    return module
