"""Versioned `.npz` files: written atomically, read with allow_pickle=False and checked."""

from __future__ import annotations

import os
import pathlib
import tempfile
import zipfile

import numpy as np


def save(path, arrays: dict[str, np.ndarray], kind: str, version: int) -> None:
    """Writes `arrays` with their kind and format version, through a temporary file + rename."""
    path = pathlib.Path(path)
    arrays = {**arrays, "kind": np.array(kind), "format_version": np.array(version)}
    handle, temporary = tempfile.mkstemp(dir=path.parent, suffix=".tmp.npz")
    try:
        with os.fdopen(handle, "wb") as file:
            np.savez(file, **arrays)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)  # as an ordinary file would be, not mkstemp's 0600
        os.replace(temporary, path)
    except BaseException:
        pathlib.Path(temporary).unlink(missing_ok=True)
        raise


def load(path, kind: str, version: int, what: str) -> dict[str, np.ndarray]:
    """Reads a file written by `save`; a missing, truncated, corrupt, wrong-kind or newer file
    raises ValueError naming the file and the problem (`what` names the kind for people)."""
    path = pathlib.Path(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {key: archive[key] for key in archive.files}
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise ValueError(f"{path}: not a readable .npz file ({error})") from None
    found = str(arrays.get("kind", ""))
    if found != kind:
        raise ValueError(f"{path}: holds {found or 'no kind'}, not {what}")
    found_version = int(arrays.get("format_version", -1))
    if found_version != version:
        raise ValueError(f"{path}: {what} format version {found_version}; this emrl reads "
                         f"{version}")
    return arrays
