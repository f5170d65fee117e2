"""Where the compiled (numba) kernels live: built with the wheel, found from any install.

Compiling the plant's and the controllers' kernels takes 10-30 s on two cores, which a first
run would pay (and an install whose ``site-packages`` is read-only would pay on every run). So:

* **The wheel carries them.** The build hook (``hatch_build.py``) runs :func:`compile_kernels`
  in the build environment and ships numba's cache files (``*.nbi`` index, ``*.nbc`` object
  code) in each kernel package's ``__pycache__``. numba's source stamp is a hash of the file's
  content and its index records numba's version and the CPU the code was built for, so an
  install on the machine that built it (``pip install .`` builds it there) loads them; any
  other numba or CPU is a cache miss and compiles.
* **A read-only install still finds them.** numba caches next to the source only when that
  ``__pycache__`` is writable; otherwise it would fall back to an empty user cache and compile.
  :func:`use_packaged_cache` puts a locator first in numba's list, for this package's files
  only, that picks the first writable of ``NUMBA_CACHE_DIR``, the package's ``__pycache__``,
  numba's user cache directory and the system temporary directory, and seeds that directory
  with the wheel's files for the function when it has no index of its own.
* :func:`kernels_cached` tells the CLI whether a run will compile, so it can say so in one
  line instead of leaving the progress bar at 0 % without a word.

This module imports nothing of the package and only the standard library at import time: the
build hook loads it without ``mujoco`` or the package's ``__init__``.
"""

from __future__ import annotations

import glob
import importlib
import os
import shutil
import sys
import tempfile
from types import ModuleType

__all__ = ["KERNEL_MODULES", "compile_kernels", "kernels_cached", "use_packaged_cache"]

#: Every module with ``cache=True`` kernels, each with a ``warm_up()`` that calls every kernel
#: with the argument types a run uses (layouts included: the plant reads MuJoCo's strided views).
KERNEL_MODULES = (
    "quadattitude.plant._kernels",
    "quadattitude.controllers._kernels",
    "quadattitude.controllers._lag_kernels",
    "quadattitude.controllers._dob_kernels",
)
#: Kernels of the controllers that only some runs use (``predictor-lag``, ``predictor-dob``).
_OPTIONAL = ("_lag_kernels", "_dob_kernels")

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def _packaged(py_file: str) -> bool:
    try:
        return os.path.commonpath([_PACKAGE_DIR, os.path.abspath(py_file)]) == _PACKAGE_DIR
    except ValueError:  # different drives
        return False


def _copy_atomically(src: str, dest: str) -> None:
    """Copy under a temporary name, then rename: processes seeding the same directory at
    once (workers of one run) never read a half-written file."""
    tmp = f"{dest}.{os.getpid()}.tmp"
    try:
        shutil.copyfile(src, tmp)
        os.replace(tmp, dest)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _make_locator() -> type:
    from numba.core import caching, config

    base = caching._CacheLocator
    mixin = caching._SourceFileBackedLocatorMixin

    class PackagedCacheLocator(mixin, base):  # type: ignore[misc, valid-type]
        """numba cache locator for this package's kernels (see the module docstring)."""

        def __init__(self, py_func, py_file: str, cache_path: str, shipped: str):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = cache_path
            self._shipped = shipped

        def get_cache_path(self) -> str:
            return self._cache_path

        def ensure_cache_path(self) -> None:
            super().ensure_cache_path()
            self._seed()

        def _seed(self) -> None:
            """Copy the wheel's index and data files of this function into the cache
            directory when it has no index of its own (a stale or foreign index is numba's
            to judge: it compiles and overwrites it)."""
            if not os.path.isdir(self._shipped) or os.path.realpath(self._shipped) == os.path.realpath(self._cache_path):
                return
            modname = os.path.splitext(os.path.basename(self._py_file))[0]
            stem = f"{modname}.*-{self._lineno}.py{sys.version_info[0]}{sys.version_info[1]}{getattr(sys, 'abiflags', '')}"
            for index in glob.glob(os.path.join(glob.escape(self._shipped), stem + ".nbi")):
                name = os.path.basename(index)
                if os.path.exists(os.path.join(self._cache_path, name)):
                    continue
                base = name[: -len(".nbi")]
                try:  # data files first, the index last: a reader never sees an index without its data
                    for data in glob.glob(os.path.join(glob.escape(self._shipped), glob.escape(base) + ".*.nbc")):
                        _copy_atomically(data, os.path.join(self._cache_path, os.path.basename(data)))
                    _copy_atomically(index, os.path.join(self._cache_path, name))
                except OSError:
                    return  # a cache we cannot fill is numba's ordinary miss

        @classmethod
        def from_function(cls, py_func, py_file: str):
            if not (isinstance(py_file, str) and os.path.exists(py_file) and _packaged(py_file)):
                return None
            shipped = os.path.join(os.path.dirname(py_file), "__pycache__")
            subpath = cls.get_suitable_cache_subpath(py_file)
            candidates = []
            if config.CACHE_DIR:
                candidates.append(os.path.join(config.CACHE_DIR, subpath))
            candidates.append(shipped)
            try:
                from numba.misc.appdirs import AppDirs

                candidates.append(os.path.join(AppDirs(appname="numba", appauthor=False).user_cache_dir, subpath))
            except Exception:  # noqa: BLE001, S110 - no user cache directory: skip it
                pass
            candidates.append(os.path.join(tempfile.gettempdir(), f"quadattitude-numba-{os.getuid() if hasattr(os, 'getuid') else 'user'}", subpath))
            for path in candidates:
                self = cls(py_func, py_file, path, shipped)
                try:
                    self.ensure_cache_path()  # creates it, checks that it is writable, seeds it
                except OSError:
                    continue
                return self
            return None

    return PackagedCacheLocator


def use_packaged_cache() -> bool:
    """Put :class:`PackagedCacheLocator` first in numba's locator list (once per process).
    Returns False, changing nothing, when numba's cache internals are not the ones this
    was written against (numba then caches as it always does)."""
    try:
        from numba.core import caching

        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
        classes = impl._locator_classes
        if any(getattr(c, "__name__", "") == "PackagedCacheLocator" for c in classes):
            return True
        classes.insert(0, _make_locator())
    except Exception:  # noqa: BLE001 - numba moved its internals: keep its own behaviour
        return False
    return True


def _dispatchers(module: ModuleType) -> list[object]:
    """The module's cached kernels, private helpers included: numba caches each
    ``@njit(cache=True)`` function under its own index, except those inlined into their
    callers (``inline="always"``), which are never compiled alone."""
    return [
        f for f in vars(module).values()
        if getattr(f, "_cache", None) is not None and hasattr(f._cache, "_cache_file")
        and getattr(getattr(f, "py_func", None), "__module__", None) == module.__name__
        and getattr(f, "targetoptions", {}).get("inline") != "always"
    ]


def kernels_cached(lag: bool = False) -> bool | None:  # lag: also the optional controllers' kernels
    """True if every kernel has an entry in numba's cache that matches its source and this
    machine's CPU, False if one has none (it will be compiled: a wheel built with another
    numba or on another CPU), None if numba's cache cannot be read."""
    modules = [importlib.import_module(m) for m in KERNEL_MODULES if lag or not m.endswith(_OPTIONAL)]
    try:
        from numba.core.registry import cpu_target

        magic = cpu_target.target_context.codegen().magic_tuple()
        for m in modules:
            for f in _dispatchers(m):
                # numba's index: empty when missing, stale (the source changed since) or
                # written by another numba; its keys are (signature, CPU, bytecode hashes)
                overloads = f._cache._cache_file._load_index()  # type: ignore[attr-defined]
                if not any(key[1] == magic for key in overloads):
                    return False
    except Exception:  # noqa: BLE001 - numba's cache internals moved: do not guess
        return None
    return True


def compile_kernels() -> list[str]:
    """Compile every kernel into numba's cache (or load it) and return the cache files that
    hold them: each kernel's index and the data files it names. The build hook ships these."""
    files: list[str] = []
    for name in KERNEL_MODULES:
        module = importlib.import_module(name)
        module.warm_up()
        for f in _dispatchers(module):
            cache_file = f._cache._cache_file  # type: ignore[attr-defined]
            overloads = cache_file._load_index()
            if not overloads:
                continue
            files.append(cache_file._index_path)
            files.extend(os.path.join(cache_file._cache_path, data) for data in overloads.values())
    return sorted(set(files))


if __name__ == "__main__":  # python -m quadattitude._compiled: compile now, list the files
    for path in compile_kernels():
        print(path)
