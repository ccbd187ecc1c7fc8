"""The kernel's scheduler counters of a process (Linux ``/proc/PID/task/*/schedstat``).

Per thread: nanoseconds on a CPU, nanoseconds runnable but waiting for a CPU (run queue), and
time slices. Summed over the threads of a process, the difference across a run says how much of
a latency was CPU work and how much was waiting for a CPU on a loaded machine. Where the file
is missing (not Linux, or a kernel without scheduler statistics) the readings are None.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple


class SchedTimes(NamedTuple):
    cpu_ns: int
    wait_ns: int
    slices: int


def _read(stat: Path) -> SchedTimes | None:
    try:
        fields = stat.read_text().split()
    except OSError:  # no such file, or the thread ended meanwhile
        return None
    return SchedTimes(*(int(f) for f in fields[:3])) if len(fields) >= 3 else None


def sched_times(pid: int) -> SchedTimes | None:
    """The sums over the live threads of ``pid``, or None where the kernel does not tell."""
    found = [t for stat in Path(f"/proc/{pid}/task").glob("*/schedstat") if (t := _read(stat))]
    if not found:
        return None
    return SchedTimes(*(sum(column) for column in zip(*found, strict=True)))


def thread_sched_times() -> SchedTimes | None:
    """The calling thread's own counters (the timing loop's), or None."""
    return _read(Path("/proc/thread-self/schedstat"))


def per_scan(before: SchedTimes | None, after: SchedTimes | None, scans: int) -> dict | None:
    """µs on a CPU and µs waiting for one, per scan, between two readings."""
    if before is None or after is None or scans <= 0:
        return None
    return {
        "cpu_us_per_scan": (after.cpu_ns - before.cpu_ns) / 1e3 / scans,
        "runqueue_wait_us_per_scan": (after.wait_ns - before.wait_ns) / 1e3 / scans,
        "switches_per_scan": (after.slices - before.slices) / scans,
    }
