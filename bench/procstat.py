"""What this process and the machine use, read from /proc (Linux): RSS, CPU
time per process, per thread and of the whole machine, and the processes a
process started. Shared by the soaks (``soak.py``, ``soak_gui.py``) and the
browser test's speed figures (``tests/test_browser.py``).

CPU times are in seconds (user + system, ``SC_CLK_TCK`` ticks); a share of
one core is a difference of two readings over the wall time between them.
"""

from __future__ import annotations

import math
import os
import re
import threading
from pathlib import Path

_HZ = os.sysconf("SC_CLK_TCK")


def _stat_cpu(path: Path) -> float:
    """[s] user + system CPU time from a /proc/.../stat file (fields after the command's ')')."""
    f = path.read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / _HZ


def rss_mb() -> float:
    """[MB] this process's resident set (VmRSS)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return math.nan


def cpu_seconds() -> float:
    """[s] CPU time of this process, every thread."""
    return _stat_cpu(Path("/proc/self/stat"))


def thread_cpu() -> dict[str, float]:
    """[s] CPU time per thread of this process, by thread name (pool threads summed:
    ThreadPoolExecutor-0_3 counts as ThreadPoolExecutor-0)."""
    names = {t.native_id: t.name for t in threading.enumerate()}
    out: dict[str, float] = {}
    for task in Path("/proc/self/task").iterdir():
        try:
            cpu = _stat_cpu(task / "stat")
        except OSError:
            continue
        name = re.sub(r"_\d+$", "", names.get(int(task.name), "other"))
        out[name] = out.get(name, 0.0) + cpu
    return out


def machine_busy() -> float:
    """[s] CPU time the whole machine has been busy (/proc/stat, every core)."""
    fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(v) for v in fields)
    return (user + nice + system + irq + softirq + steal) / _HZ


def descendants(pid: int) -> list[int]:
    """Every process started (directly or not) by ``pid`` (a test's Playwright driver and browser)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def tree_cpu() -> float:
    """[s] CPU time of this process and of every process it started."""
    total = 0.0
    for pid in [os.getpid(), *descendants(os.getpid())]:
        try:
            total += _stat_cpu(Path(f"/proc/{pid}/stat"))
        except OSError:
            continue
    return total


def children_yield(niceness: int = 15) -> None:
    """Every process this one started runs at a lower priority: software WebGL draws the tabs
    on the CPU, on the cores the server runs on, and a page drawn by a GPU would leave the CPU
    to the server."""
    for pid in descendants(os.getpid()):
        try:
            os.setpriority(os.PRIO_PROCESS, pid, niceness)
        except OSError:
            pass
