"""Numba's on-disk cache shared safely by the parallel processes of a study or a cluster.

numba saves a kernel's compiled code without a lock (numba 0.68,
``IndexDataCacheFile.save``: load the index, pick the first free data file, write the index,
then the data). Two processes that save *different* signatures of one function at the same
moment (the double- and single-precision time-step loops, a study's first jobs on a cold
cache) can leave the index pointing one signature at the other's machine code, and numba
does not check the signature of what it loads: every later process would run the wrong code
on its arguments. Two locks, files beside the cache, keep that from happening without
making one compile wait for another:

- Every save of a cmdea function's code (numba's ``Cache.save_overload``, patched by
  :func:`key_on_kernel_sources`) holds the cache directory's save lock (:data:`LOCK_NAME`)
  for the few milliseconds of the write: saves of different signatures never overlap.
- The first call of a kernel with new argument types in a process, the one that compiles it
  or loads it, holds the lock of that kernel *and those types* (:func:`compile_lock_path`): a
  second process with the same types waits, then loads what the first saved instead of
  compiling it again, while one with other types compiles at the same time on another core
  (a study's GA kernel in single precision beside its records' kernel in double). Later calls
  with the same types take no lock.

A first call whose code numba's cache already holds completely needs no lock: it only loads.
That is an index entry for these types (numba's own key: the signature, the CPU and the
function's bytecode) whose data file was written no earlier than the index last was (numba
writes a new entry's index before its data, and another process's later entry rewrites the
index). Anything else, or any doubt (numba's internals read differently), goes through the
types' lock. numba writes each file to a temporary name and renames it, so a load never reads
half a file. A compile holds its types' lock and then, for each save, the save lock; the save
lock is never held while waiting for another: no two processes can wait on each other.

numba keys a cached function on the content of its own source file, but the kernel's machine
code also holds what it calls in ``tiled.py`` and the constants it reads from ``vehicle.py``:
an edit there alone would leave the old kernel in the cache, run by every later process.
:func:`key_on_kernel_sources` (called by those modules before they compile anything) keys
every cached function of the kernel's modules on all of :data:`KERNEL_SOURCES` instead.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from numba.core import caching

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no lock, numba's own behaviour
    fcntl = None

LOCK_NAME = "cmdea-save.lock"  # the cache directory's: held while cmdea code is saved
_COMPILE_LOCK = "cmdea-compile-{digest}.lock"  # one kernel with one set of argument types

# The modules whose source the compiled kernel depends on: the time-step loop, the tiled
# products it calls and the vehicle's constants it freezes.
KERNEL_SOURCES = ("integration.py", "tiled.py", "vehicle.py")
_PACKAGE = os.path.dirname(os.path.abspath(__file__))
_KERNEL_FILES = tuple((name, os.path.join(_PACKAGE, name)) for name in KERNEL_SOURCES)
_KERNEL_PATHS = frozenset(path for _, path in _KERNEL_FILES)

_ready: set[tuple] = set()
_held = threading.RLock()
_open_locks: dict[str, list] = {}  # lock path -> [open file or None, depth] (re-entrant)
_warned = False


def type_key(value: Any) -> Any:
    """What numba types an argument by, cheaply (dtype, rank and layout of every array,
    recursively through the kernel's NamedTuples; the Python type of anything else)."""
    if isinstance(value, np.ndarray):
        return (value.dtype.num, value.ndim, value.flags.c_contiguous, value.flags.f_contiguous)
    if isinstance(value, tuple):
        return (type(value), *map(type_key, value))
    return type(value)


def call(kernel: Any, *args: Any) -> Any:
    """``kernel(*args)``; the first call with these argument types in this process under
    the lock of the kernel and those types (see the module's docstring)."""
    key = (kernel, type_key(args))
    if key in _ready:
        return kernel(*args)
    if not hasattr(kernel, "stats"):  # not a numba dispatcher (NUMBA_DISABLE_JIT): no cache
        return kernel(*args)
    if cached(kernel, args):
        result = kernel(*args)
    else:
        with locked(compile_lock_path(kernel, args)):
            result = kernel(*args)
    _ready.add(key)
    return result


def cached(kernel: Any, args: tuple) -> bool:
    """Whether numba's cache holds ``kernel``'s code for these arguments completely: an entry
    of the index (fresh for the source) whose data file is not older than the index. False
    where that cannot be told (numba 0.68's ``Cache`` internals, read here, differ)."""
    try:
        cache = kernel._cache
        signature = tuple(kernel.typeof_pyval(a) for a in args)
        entry = cache._index_key(signature, kernel.targetctx.codegen())
        files = cache._cache_file
        name = files._load_index().get(entry)
        if name is None:
            return False
        index_written = os.stat(files._index_path).st_mtime_ns
        return os.stat(files._data_path(name)).st_mtime_ns >= index_written
    except Exception:  # noqa: BLE001 - any doubt: the lock
        return False


def lock_path(kernel: Any) -> str:
    """The save lock: in the directory numba caches ``kernel`` in."""
    return _save_lock_path(kernel.stats.cache_path)


def _save_lock_path(cache_path: str) -> str:
    return os.path.join(cache_path, LOCK_NAME)


def compile_lock_path(kernel: Any, args: tuple) -> str:
    """The lock of ``kernel`` with the types numba gives ``args``, beside its cache."""
    signature = tuple(kernel.typeof_pyval(a) for a in args)
    name = f"{kernel.py_func.__module__}.{kernel.py_func.__qualname__}{signature}"
    digest = hashlib.sha256(name.encode()).hexdigest()[:16]
    return os.path.join(kernel.stats.cache_path, _COMPILE_LOCK.format(digest=digest))


@contextmanager
def locked(path: str) -> Iterator[None]:
    """Hold the exclusive lock on the file ``path`` (re-entrant in a process: a nested hold
    must not flock again, since a second open file would wait on the first).

    Where no lock can be taken (a read-only cache, a file system without locks) the call
    goes on without one, after a warning on stderr: numba's own behaviour."""
    with _held:
        entry = _open_locks.get(path)
        if entry is None:
            entry = _open_locks[path] = [_acquire(path), 0]
        entry[1] += 1
        try:
            yield
        finally:
            entry[1] -= 1
            if entry[1] == 0:
                del _open_locks[path]
                if entry[0] is not None:
                    entry[0].close()  # closing the file releases its lock


def _acquire(path: str):
    global _warned
    if fcntl is None:
        return None
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        handle = open(path, "a")  # noqa: SIM115 - held until the compile is over
    except OSError as err:
        reason = err
    else:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX)
            return handle
        except OSError as err:
            handle.close()
            reason = err
    if not _warned:
        print(f"cmdea: no lock on numba's cache ({path}: {reason}); compiling without one",
              file=sys.stderr)
        _warned = True
    return None


# ----------------------------------------------------------------------- the kernel's sources
@functools.cache
def _file_hash(path: str, st_mtime_ns: int, st_size: int) -> bytes:
    with open(path, "rb") as handle:  # mtime and size in the key: an edit is hashed anew
        return hashlib.sha256(handle.read()).digest()


def kernel_sources_stamp() -> bytes:
    """One hash of the content of every file of :data:`KERNEL_SOURCES`."""
    digest = hashlib.sha256()
    for name, path in _KERNEL_FILES:
        st = os.stat(path)
        digest.update(name.encode() + b"\0" + _file_hash(path, st.st_mtime_ns, st.st_size))
    return digest.digest()


class _KernelSourcesStamp:
    """A numba cache locator's mixin: a kernel module's functions are fresh only while every
    kernel source is unchanged (numba's own stamp: their own file's content)."""

    def get_source_stamp(self):
        stamp = super().get_source_stamp()
        if os.path.abspath(self._py_file) in _KERNEL_PATHS:
            return stamp, kernel_sources_stamp()
        return stamp


def _is_cmdea_code(cache: Any) -> bool:
    """Whether a numba cache holds a function of this package (any doubt: yes)."""
    try:
        path = os.path.abspath(cache._py_func.__code__.co_filename)
    except Exception:  # noqa: BLE001 - any doubt: the lock
        return True
    return path.startswith(_PACKAGE + os.sep)


def lock_saves() -> None:
    """Make every save of a cmdea function's code to numba's cache hold the cache
    directory's save lock (idempotent; see the module's docstring). Where numba's cache is
    not as read here (numba 0.68), nothing changes."""
    original = getattr(caching.Cache, "save_overload", None)
    if original is None or getattr(original, "_cmdea_locked", False):
        return

    @functools.wraps(original)
    def save_overload(self, sig, data):
        if not _is_cmdea_code(self):
            return original(self, sig, data)
        with locked(_save_lock_path(self._cache_path)):
            return original(self, sig, data)

    save_overload._cmdea_locked = True
    caching.Cache.save_overload = save_overload


def key_on_kernel_sources() -> None:
    """Make numba's file-backed cache locators stamp the kernel's modules with
    :func:`kernel_sources_stamp`, and lock its saves (:func:`lock_saves`); idempotent, before
    the modules' functions are decorated, since numba picks a function's locator then. Other
    files keep numba's own stamp. Where numba's cache internals are not as read here (numba
    0.68), nothing changes."""
    lock_saves()
    impl = getattr(caching, "CacheImpl", None)
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list):  # pragma: no cover - another numba
        return
    mixin = getattr(caching, "_SourceFileBackedLocatorMixin", None)
    if mixin is None or not hasattr(mixin, "get_source_stamp"):  # pragma: no cover
        return
    for i, cls in enumerate(classes):
        # Only the locators that stamp a plain source file (not a zip's member, say).
        if (isinstance(cls, type) and issubclass(cls, mixin)
                and cls.get_source_stamp is mixin.get_source_stamp):
            classes[i] = type(cls.__name__, (_KernelSourcesStamp, cls), {"__module__": __name__})
