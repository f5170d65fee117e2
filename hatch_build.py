"""Wheel build hook: compile the numba kernels while the wheel is built, and ship them.

A first run would otherwise spend 10-30 s compiling (see ``quadattitude/_compiled.py``).
The hook runs ``quadattitude._compiled.compile_kernels`` in a subprocess of the build
environment (which has numba and numpy: the hook's ``dependencies`` in pyproject.toml), with
the package's ``__init__`` bypassed so that nothing else (mujoco, gymnasium) is needed. numba
writes its cache next to the sources, in each kernel package's ``__pycache__``; the hook adds
exactly the files the kernels use to the wheel. An editable install uses the source tree, so
there the compile alone is enough.

If the compile fails, the wheel is built without the cache (a warning says so) and the first
run compiles, as it would without this hook. ``QUADATTITUDE_NO_PRECOMPILE=1`` skips it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

# Import the kernel modules without the package's __init__ (it imports mujoco): register the
# packages as bare namespaces over their directories, then let _compiled compile and list.
_COMPILE = r"""
import os, sys, types
root = sys.argv[1]
for name in ("quadattitude", "quadattitude.plant", "quadattitude.controllers"):
    module = types.ModuleType(name)
    module.__path__ = [os.path.join(root, *name.split("."))]
    sys.modules[name] = module
from quadattitude._compiled import compile_kernels
for path in compile_kernels():
    print(path)
"""


class CustomBuildHook(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        if os.environ.get("QUADATTITUDE_NO_PRECOMPILE") == "1":
            return
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # cache in the tree
        env["NUMBA_DISABLE_JIT"] = "0"
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", _COMPILE, self.root], env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
            self.app.display_warning(f"quadattitude: kernels not precompiled ({tail}); the first run will compile them")
            return
        files = [line for line in proc.stdout.splitlines() if line.strip()]
        self.app.display_info(f"quadattitude: {len(files)} numba cache files compiled in {time.perf_counter() - t0:.1f} s")
        if version == "editable":
            return  # the editable install runs from the tree, where the cache now is
        package_root = os.path.join(self.root, "quadattitude")
        for path in files:
            rel = os.path.relpath(path, package_root)
            if rel.startswith(".."):
                continue  # outside the package (cannot happen with NUMBA_CACHE_DIR unset)
            build_data["force_include"][path] = os.path.join("quadattitude", rel)
