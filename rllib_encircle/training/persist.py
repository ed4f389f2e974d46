"""Copy a file or folder the run has just written into the trial's storage dir at once.

Under Tune the trainable writes into its working dir (``algorithm.logdir``). Tune's artifact sync would
copy that dir to the trial's storage dir only with a checkpoint or every ``SyncConfig.sync_period``
(300 s), so a run killed in between would lose what it wrote since: a passed stage's module, the last
recorded episodes. The callbacks call :func:`persist_to_trial` right after writing such a file, so it is
in the trial dir before the next update starts; ``encircle train`` turns Tune's artifact sync off. With a
Tuner of your own that keeps it on, the copy first waits for a sync in progress.

Each copy lands under a hidden temporary name and is then renamed, so a kill during the copy leaves the
old state (or nothing), never half a module or a truncated MCAP file. Without Tune
(``algorithm._storage`` is None) ``algorithm.logdir`` is already the trial dir and nothing is copied.
"""

from __future__ import annotations

import logging
import posixpath
from pathlib import Path
from typing import Any

logger = logging.getLogger(__name__)


def persist_to_trial(algorithm: Any, local_path: str | Path) -> str | None:
    """Copy ``local_path`` (under ``algorithm.logdir``) to the same place under the trial's storage dir.

    Args:
        algorithm: the Algorithm (a Tune Trainable); its ``_storage`` is Tune's storage context.
        local_path: a complete file or folder inside the working dir.

    Returns:
        The path written on the storage filesystem, or None when there is nothing to copy (no Tune, or
        ``local_path`` outside the working dir).
    """
    storage = getattr(algorithm, "_storage", None)
    if storage is None:
        return None
    local = Path(local_path).resolve()
    try:
        relative = local.relative_to(Path(storage.trial_working_directory).resolve())
    except ValueError:
        return None  # written somewhere the user chose: not Tune's to sync
    import pyarrow.fs as pafs

    _wait_for_tune_sync(storage)
    fs = storage.storage_filesystem
    target = posixpath.join(storage.trial_fs_path, relative.as_posix())
    parent, name = posixpath.split(target)
    tmp = posixpath.join(parent, f".{name}.tmp")
    fs.create_dir(parent, recursive=True)
    _delete(fs, tmp)
    if local.is_dir():
        fs.create_dir(tmp, recursive=True)
    pafs.copy_files(str(local), tmp, destination_filesystem=fs)
    _delete(fs, target)
    fs.move(tmp, target)
    return target


def _wait_for_tune_sync(storage: Any) -> None:
    """Let a background artifact sync finish first, so it cannot write into the folder being replaced."""
    syncer = getattr(storage, "syncer", None)
    if syncer is None:
        return
    try:
        syncer.wait()
    except Exception as error:  # a failed periodic sync is Tune's to report; the copy below goes on
        logger.warning("Tune's artifact sync failed before a direct copy: %s", error)


def _delete(fs: Any, path: str) -> None:
    """Remove a file or folder at ``path`` on ``fs`` if there is one."""
    import pyarrow.fs as pafs

    info = fs.get_file_info(path)
    if info.type == pafs.FileType.Directory:
        fs.delete_dir(path)
    elif info.type == pafs.FileType.File:
        fs.delete_file(path)
