"""A process's own working set on Linux, measured from a reset peak (tests and benches).

``resource.getrusage(...).ru_maxrss`` is the peak since the process started, so a "before"
taken from it already holds whatever peaked earlier (building the mesh), and a later peak
below it is invisible. Writing ``5`` to ``/proc/self/clear_refs`` resets the kernel's peak
(``VmHWM``) to the current resident size; :func:`start` does that and returns the resident
size, :func:`peak_above` the peak since then above it. MB = 2**20 bytes.
"""

from __future__ import annotations


def _status_mb(key: str) -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
    raise RuntimeError(f"{key} not in /proc/self/status")


def start() -> float:
    """Reset the peak to the current resident size; returns that size (MB)."""
    with open("/proc/self/clear_refs", "w") as refs:
        refs.write("5")
    return _status_mb("VmRSS")


def peak_above(base: float) -> float:
    """The peak resident size since :func:`start` above ``base`` (MB)."""
    return _status_mb("VmHWM") - base
