"""A real-time scheduling policy for the calling thread, where the system permits it (Linux).

Shared by the bot's ignition thread (SCHED_FIFO) and the composed launcher's executor thread
(SCHED_RR: its timers are the 50 Hz loops, and a CPU hog on the other core stretched their period
p99 to 27 ms at the normal policy, 24 ms at nice -10, 20.5 ms at SCHED_RR 10). Nothing here raises
for lack of permission: each call returns what it obtained and why not, for the caller's WARN.
`os.sched_setscheduler(0, ...)`: on Linux pid 0 is the calling thread, not the process
(sched_setscheduler(2), NOTES). A thread started later inherits its creator's policy unless that
creator asked reset_on_fork; otherwise a worker that must not run real-time calls set_other().
EPERM without CAP_SYS_NICE or an RLIMIT_RTPRIO at least the priority (systemd: LimitRTPRIO=).
"""

from __future__ import annotations

import errno
import os
import resource

POLICIES = {"fifo": "SCHED_FIFO", "rr": "SCHED_RR"}


def limit_text(which: int) -> str:
    soft, hard = resource.getrlimit(which)

    def fmt(v: int) -> str:
        return "unlimited" if v == resource.RLIM_INFINITY else str(v)

    return f"soft {fmt(soft)}, hard {fmt(hard)}"


def set_realtime(priority: int, policy: str = "fifo", reset_on_fork: bool = False) -> tuple[bool, str]:
    """SCHED_FIFO or SCHED_RR (`policy` fifo | rr) at `priority` for the calling thread:
    (obtained, why or what). reset_on_fork: threads and processes it starts later begin at
    SCHED_OTHER (SCHED_RESET_ON_FORK, sched(7)), not at its policy."""
    name = POLICIES.get(policy)
    if name is None:
        return False, f"policy {policy!r} is not one of {', '.join(POLICIES)}"
    if not hasattr(os, "sched_setscheduler") or not hasattr(os, name):
        return False, f"os.sched_setscheduler / {name} not available on this platform"
    code = getattr(os, name)
    lo, hi = os.sched_get_priority_min(code), os.sched_get_priority_max(code)
    if not lo <= priority <= hi:
        return False, f"priority {priority} outside {name}'s {lo}..{hi}"
    flag = getattr(os, "SCHED_RESET_ON_FORK", 0) if reset_on_fork else 0
    if reset_on_fork and not flag:
        return False, "SCHED_RESET_ON_FORK not available on this platform"
    try:
        os.sched_setscheduler(0, code | flag, os.sched_param(priority))
    except PermissionError:
        return False, (f"EPERM: no CAP_SYS_NICE and RLIMIT_RTPRIO ({limit_text(resource.RLIMIT_RTPRIO)}) below "
                       f"{priority} (systemd: LimitRTPRIO=)")
    except OSError as exc:
        return False, f"{errno.errorcode.get(exc.errno or 0, exc.errno)}: {exc.strerror}"
    got = os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
    if got != code:
        return False, f"sched_setscheduler returned but the policy reads {got}"
    return True, f"{name} priority {os.sched_getparam(0).sched_priority}"


def set_other() -> tuple[bool, str]:
    """Back to SCHED_OTHER for the calling thread (a worker thread reused after the window)."""
    if not hasattr(os, "sched_setscheduler"):
        return False, "os.sched_setscheduler not available"
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError as exc:
        return False, f"{errno.errorcode.get(exc.errno or 0, exc.errno)}: {exc.strerror}"
    return True, "SCHED_OTHER"
