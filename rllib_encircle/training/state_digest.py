"""A short digest of learner state (module weights, optimizer moments), to show what a restore loaded.

:func:`state_digest` hashes a nested mapping of arrays and numbers the same way whether it comes from a
live learner (``LearnerGroup.get_state``) or from the pickles of an algorithm checkpoint on disk, so that a
resumed run's first result can be compared with the checkpoint it claims to continue.

Example:
    >>> import numpy as np
    >>> state_digest({"b": np.zeros(2, np.float32), "a": 1.0}) == state_digest({"a": 1.0, "b": np.zeros(2)})
    False
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any

import numpy as np


def state_digest(state: Any) -> str:
    """sha256 (hex) of ``state``: mappings by sorted key, arrays by dtype, shape and bytes, the rest by repr.

    Args:
        state: nested mappings, lists and tuples of numpy arrays (or objects with ``.numpy()``, e.g. torch
            tensors on the CPU) and plain numbers.
    """
    digest = hashlib.sha256()
    _feed(digest, state)
    return digest.hexdigest()


def _feed(digest: Any, value: Any) -> None:
    if isinstance(value, Mapping):
        for key in sorted(value, key=str):
            digest.update(f"<{key}>".encode())
            _feed(digest, value[key])
    elif isinstance(value, list | tuple):
        digest.update(f"[{len(value)}]".encode())
        for item in value:
            _feed(digest, item)
    else:
        array = value.numpy() if hasattr(value, "numpy") and not isinstance(value, np.ndarray) else value
        if isinstance(array, np.ndarray):
            digest.update(f"{array.dtype.str}{array.shape}".encode())
            digest.update(np.ascontiguousarray(array).tobytes())
        else:
            digest.update(repr(float(array) if isinstance(array, np.floating | float | int) else array).encode())
