"""The machine a run was measured on, for report headers: CPU, cores, Python, package versions.

Reports and benchmarks print these so that a reader can tell how comparable two runs are (the
machine may be shared: hence the load averages).
"""

from __future__ import annotations

import os
import platform

from fpik_pin.tracking import package_versions


def versions() -> str:
    """The versions of the packages a result depends on, as one line ("pin 3.1, numpy ...")."""
    return ", ".join(f"{name} {v}" for name, v in package_versions().items())


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo on Linux), or the platform's best guess."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine() -> str:
    """A one-line description of this machine."""
    return (
        f"{platform.system()} {platform.machine()}, {os.cpu_count()} cores ({cpu_model()}), "
        f"Python {platform.python_version()}"
    )


def load_average() -> str:
    """The 1, 5 and 15 minute load averages (the machine may be shared), or "n/a"."""
    try:
        return ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


__all__ = ["cpu_model", "load_average", "machine", "versions"]
