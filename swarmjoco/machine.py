"""The machine and software stack a process runs on: what a run records, and how two differ.

A run is bit-identical only on one machine and stack (README, "Reproducibility"): the CPU
model decides which SIMD paths round the last bits, and every installed package's version may
too. `machine()` is what evolution records per session; `differences()` names what changed.
"""

from __future__ import annotations

import platform
from functools import cache
from importlib import metadata
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name ('AMD EPYC 9B14', 'Intel(R) Xeon(R) Processor', ...)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


@cache
def machine() -> dict:
    """CPU model, architecture, Python and the version of every installed distribution."""
    packages = {}
    for dist in metadata.distributions():
        name = (dist.metadata["Name"] or "").lower().replace("_", "-")
        if name and name not in ("pip", "setuptools", "wheel"):
            packages[name] = dist.version
    return {
        "cpu": cpu_model(),
        "arch": platform.machine(),
        "python": platform.python_version(),
        "packages": dict(sorted(packages.items())),
    }


def differences(old: dict, new: dict) -> list[str]:
    """What differs between two `machine()` records, one short phrase each."""
    out = [
        f"{key} {old.get(key)!r} there, {new.get(key)!r} here"
        for key in ("cpu", "arch", "python")
        if old.get(key) != new.get(key)
    ]
    a, b = old.get("packages", {}), new.get("packages", {})
    for name in sorted(set(a) | set(b)):
        if a.get(name) != b.get(name):
            out.append(f"{name} {a.get(name, 'absent')} there, {b.get(name, 'absent')} here")
    return out
