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
import pickle
from pathlib import Path
from typing import Any

CTOR_FILE = "class_and_ctor_args.pkl"
STATE_FILE = "module_state.pkl"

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
    info = restricted_load(folder / CTOR_FILE)
    if not isinstance(info, dict) or info.get("class") is not EncircleRLModule:
        got = info.get("class") if isinstance(info, dict) else type(info)
        raise CheckpointRefused(f"{folder / CTOR_FILE} holds {got!r}, not an EncircleRLModule")
    args, kwargs = info["ctor_args_and_kwargs"]
    module = EncircleRLModule(*args, **kwargs)
    state = restricted_load(folder / STATE_FILE)
    if not isinstance(state, dict):
        raise CheckpointRefused(f"{folder / STATE_FILE} holds a {type(state).__name__}, not a state dict")
    try:
        module.load_state_dict({k: torch.as_tensor(v) for k, v in state.items()}, strict=True)
    except RuntimeError as err:
        first = str(err).splitlines()[0]
        raise ValueError(f"{folder}: the weights do not fit EncircleRLModule ({first})") from None
    return module
