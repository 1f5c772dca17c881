"""Where a saved figure came from: the commit, the packages, the machine, the date, the command
and its parameters.

A figure in the README is only as good as what it can be traced back to: `provenance` is
stamped into every saved bench result, and `require` refuses a saved result that lacks it,
so a hand-edited or foreign file cannot end up as a README figure.
"""

from __future__ import annotations

import datetime
import importlib.metadata
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

from acef.errors import InputError

PACKAGES = ("acef", "mujoco", "numpy", "scipy", "mink", "daqp", "pyzmq", "msgpack", "torch",
            "dynamixel-sdk", "xarm-python-sdk", "ur-rtde", "panda-python", "playwright")
FIELDS = ("commit", "dirty", "versions", "machine", "date", "command", "parameters")
_ROOT = Path(__file__).resolve().parents[2]


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(_ROOT), *args], capture_output=True,
                              text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def versions() -> dict[str, str]:
    """Python and each installed package of `PACKAGES` (absent ones are left out)."""
    found = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return found


def machine() -> dict[str, Any]:
    """The CPUs this process may use and their model, the OS, the load when it started."""
    model = platform.processor() or None
    try:
        with open("/proc/cpuinfo") as info:
            model = next((line.split(":", 1)[1].strip() for line in info
                          if line.startswith("model name")), model)
    except OSError:
        pass
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"cpus": os.cpu_count(), "usable_cpus": usable, "cpu_model": model,
            "system": f"{platform.system()} {platform.release()}",
            "load_average_1_5_15": None if load is None else [round(v, 2) for v in load]}


def provenance(parameters: dict[str, Any], command: list[str] | None = None) -> dict[str, Any]:
    """Everything needed to say which code, on what, measured a result with `parameters`."""
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {
        "commit": _git("rev-parse", "HEAD"),
        "dirty": None if status is None else bool(status),
        "dirty_paths": None if status is None else [line[3:] for line in status.splitlines()],
        "versions": versions(),
        "machine": machine(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": ["acef", *sys.argv[1:]] if command is None else command,
        "parameters": parameters,
    }


def require(record: Any, source: str | Path) -> dict[str, Any]:
    """`record`'s provenance; a record without one (or missing a field) is refused in one
    line naming the file and how to make a good one."""
    stamp = record.get("provenance") if isinstance(record, dict) else None
    missing = [f for f in FIELDS if not isinstance(stamp, dict) or f not in stamp]
    if missing:
        raise InputError(f"{source} has no provenance ({', '.join(missing)} missing): only "
                         "results saved by the command that measured them count; rerun it "
                         "with --save DIR")
    return stamp
