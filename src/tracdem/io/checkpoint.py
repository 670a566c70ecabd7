"""Checkpoint files: the complete restartable state as named numpy arrays plus scalar attributes, in HDF5.

Layout::

    /                  attrs: the caller's attrs (str / int / float / bool), e.g. step, time, dt, scenario hash
    /arrays            attrs: format="tracdem.checkpoint", format_version=1
    /arrays/<name>     one dataset per array, stored with its exact dtype and shape (contiguous, no filters);
                       names may contain "/" (nested groups)

Every array reads back bit-exactly (dtype, byte order and shape preserved; 0-d and empty arrays included).
Writing is atomic: the file is written to ``path.with_suffix(".tmp")``, fsynced, and moved onto ``path`` with
``os.replace``, so ``path`` is always either the previous complete checkpoint or the new complete one.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

FORMAT_NAME = "tracdem.checkpoint"
FORMAT_VERSION = 1

__all__ = ["read_checkpoint", "write_checkpoint"]


def _attr(key: str, value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return np.bool_(value)
    if isinstance(value, (int, np.integer)):
        return np.int64(value)
    if isinstance(value, (float, np.floating)):
        return np.float64(value)
    if isinstance(value, str):
        return value
    raise TypeError(f"checkpoint attribute {key!r}: expected str, int, float or bool, got {type(value).__name__}")


def _py(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def write_checkpoint(path: str | os.PathLike, arrays: Mapping[str, np.ndarray], attrs: Mapping[str, Any]) -> Path:
    """Write ``arrays`` and ``attrs`` to ``path`` atomically (temp file, fsync, ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    if tmp == path:
        tmp = path.with_name(path.name + ".tmp")
    try:
        with h5py.File(tmp, "w") as f:
            for key, value in attrs.items():
                f.attrs[key] = _attr(key, value)
            group = f.create_group("arrays")
            group.attrs["format"] = FORMAT_NAME
            group.attrs["format_version"] = FORMAT_VERSION
            for name, arr in arrays.items():
                a = np.asarray(arr)
                if a.dtype.kind not in "biufc":
                    raise TypeError(f"checkpoint array {name!r}: unsupported dtype {a.dtype}")
                group.create_dataset(name, data=a, dtype=a.dtype)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass
    return path


def read_checkpoint(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a checkpoint: ``(arrays, attrs)``, arrays bit-exact, attrs as plain Python values.

    A truncated or corrupt file raises ``tracdem.io.results.DamagedResultsError`` (an ``OSError``) naming it.
    """
    from tracdem.io.results import DamagedResultsError, _damage_reason, check_file_size

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(path)
    check_file_size(path)
    arrays: dict[str, np.ndarray] = {}
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise DamagedResultsError(path, _damage_reason(e)) from None
    with f:
        if "arrays" not in f or f["arrays"].attrs.get("format") != FORMAT_NAME:
            raise ValueError(f"{path} is not a tracdem checkpoint")
        try:
            attrs = {k: _py(v) for k, v in f.attrs.items()}

            def visit(name: str, obj: Any) -> None:
                if isinstance(obj, h5py.Dataset):
                    data = obj[()]
                    arrays[name] = np.asarray(data, dtype=obj.dtype).reshape(obj.shape)

            f["arrays"].visititems(visit)
        except (OSError, KeyError, RuntimeError) as e:
            raise DamagedResultsError(path, _damage_reason(e)) from None
    return arrays, attrs
