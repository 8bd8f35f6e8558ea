"""Small helpers shared by marl's Python modules."""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["CoreViews", "atomic_write_text", "deep_merge", "exclusive", "fsync_tree", "in_use_error"]


def deep_merge(base: Mapping[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """A new dict: ``base`` with ``update`` applied; nested mappings merge key by key,
    anything else replaces (the rule the core applies to config overrides)."""
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def fsync_tree(path: Path) -> None:
    """Flush a file, or every file of a folder and the folders themselves, to the disk."""
    paths = [path] if path.is_file() else [*sorted(path.rglob("*")), path]
    for item in paths:
        fd = os.open(item, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write_text(path: Path, text: str) -> None:
    """Replace ``path`` by ``text`` so that a reader (or a crash) sees the old file or the
    new one, never a part: write a temporary file, flush it to the disk, rename it."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _in_use(owner: object) -> Exception:
    from marl import EnvStateError

    return EnvStateError(
        f"{type(owner).__name__} is being used by another thread: an env or batch steps in one thread "
        "at a time (this call did nothing); give each thread its own"
    )


def exclusive(method: Callable) -> Callable:
    """One call of the decorated methods of an object at a time: a call that finds another
    thread inside one fails at once with EnvStateError and does nothing. The whole call is
    covered (the core step and the reads of its outputs after it), which pyo3's own check
    of each core call alone does not give."""

    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        lock = self.__dict__.setdefault("_exclusive_lock", threading.Lock())  # setdefault is atomic
        if not lock.acquire(blocking=False):
            raise _in_use(self)
        try:
            return method(self, *args, **kwargs)
        finally:
            lock.release()

    return guarded


def in_use_error(error: RuntimeError, owner: object) -> Exception:
    """The exception to raise for ``error`` from a core env or batch call: pyo3 refuses a
    call on an object another thread is using (its "Already borrowed" error) before the
    call does anything, which this names; other errors pass through unchanged."""
    if not str(error).startswith("Already"):
        return error
    return _in_use(owner)


class CoreViews:
    """Pickling and copying (``copy.deepcopy``, cloudpickle) of a Python env over a core
    env or batch. The core object pickles itself (its constructor's arguments and its
    state, ``cdpr::snapshot``); the attributes derived from it, named in ``_derived``
    (views of its buffers, a renderer), are left out and rebuilt by ``_bind``, and the lock
    of :func:`exclusive` is a new one. Everything else is pickled as it is."""

    _derived: tuple[str, ...] = ()

    def _bind(self) -> None:
        """Make the attributes named in ``_derived`` from the core object."""
        raise NotImplementedError

    def __getstate__(self) -> dict[str, Any]:
        left_out = {*self._derived, "_exclusive_lock"}
        return {key: value for key, value in self.__dict__.items() if key not in left_out}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind()
