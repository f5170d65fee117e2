"""A third-party controller for the plugin tests (test_plugins, test_ray): the damper's source,
and a wheel that installs it with an entry point. Imported by the tests, not collected."""

from __future__ import annotations

import base64
import hashlib
import zipfile
from pathlib import Path

__all__ = ["DAMPER", "build_damper_wheel"]

DAMPER = '''
"""A pure rate damper, -gain * Omega, as a third-party controller."""
import numpy as np


class Damper:
    """-gain * Omega_body (N m), ignoring the attitude and the delay."""

    def __init__(self, *, delay, control_dt, gain=0.5):
        self.gain = gain

    def reset(self, torque_history=None):
        pass

    def __call__(self, R, omega_body):
        return -self.gain * np.asarray(omega_body)
'''


def build_damper_wheel(out_dir: Path) -> Path:
    """``qa_damper-0.1-py3-none-any.whl``: the module and its dist-info, entry point included.

    Written directly (a wheel is a zip archive, PEP 427), so that no build backend or network
    is needed; pip then installs it as it installs any wheel.
    """
    name, version = "qa_damper", "0.1"
    dist = f"{name}-{version}.dist-info"
    files = {
        f"{name}.py": DAMPER,
        f"{dist}/METADATA": f"Metadata-Version: 2.1\nName: qa-damper\nVersion: {version}\n",
        f"{dist}/WHEEL": "Wheel-Version: 1.0\nGenerator: quadattitude-tests\nRoot-Is-Purelib: true\nTag: py3-none-any\n",
        f"{dist}/entry_points.txt": "[quadattitude.controllers]\ndamper = qa_damper:Damper\n",
    }
    record = []
    for path, text in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(text.encode()).digest()).rstrip(b"=").decode()
        record.append(f"{path},sha256={digest},{len(text.encode())}")
    record.append(f"{dist}/RECORD,,")
    files[f"{dist}/RECORD"] = "\n".join(record) + "\n"
    wheel = out_dir / f"{name}-{version}-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w") as zf:
        for path, text in files.items():
            zf.writestr(path, text)
    return wheel
