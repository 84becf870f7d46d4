"""Make the calling thread real-time where the system permits it, and say what it got.

Nothing here raises for lack of permission: each helper returns what it obtained and why not, so
the node WARNs on /diagnostics and flies on the best it has (the sample path still fires).

- SCHED_FIFO: `os.sched_setscheduler(0, SCHED_FIFO, ...)`. On Linux pid 0 is the calling thread,
  not the process (sched_setscheduler(2), NOTES: "the Linux implementation ... per-thread"), so
  call it on the ignition thread itself. EPERM without CAP_SYS_NICE or an RLIMIT_RTPRIO at least
  the priority (systemd: LimitRTPRIO=).
- mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) through libc: no page fault in the window (the Pi Zero 2 W
  has 512 MB and an SD card: a major fault costs ms). ENOMEM when RLIMIT_MEMLOCK is below the
  process's size (systemd: LimitMEMLOCK=infinity), EPERM without CAP_IPC_LOCK. Process-wide.
- `ignition_window()`: gc collected then disabled inside the window (a full collection of a ROS
  process takes ms), and Python's GIL switch interval lowered: a thread woken from a sleep waits
  for the GIL up to that interval (5 ms by default) while another thread runs bytecode; both are
  process-wide and restored on exit.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import gc
import os
import resource
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from speer_common import rt_sched
from speer_common.rt_sched import limit_text as _limit_text
from speer_common.rt_sched import set_other as set_other  # the bot's worker threads after the window

MCL_CURRENT = 1  # <sys/mman.h>, asm-generic (x86, arm, arm64)
MCL_FUTURE = 2
MCL_ONFAULT = 4  # Linux >= 4.4: lock pages as they are touched, not every page of every mapping now
DEFAULT_PRIORITY = 70  # above threaded IRQs (50 on PREEMPT_RT): it sleeps but for a 200 us spin, starving none
WINDOW_SWITCH_INTERVAL_S = 0.0002


@dataclass(frozen=True)
class RtStatus:
    fifo: bool
    priority: int  # the priority obtained (0: not FIFO)
    fifo_reason: str
    memlocked: bool
    memlock_reason: str

    def warnings(self) -> list[str]:
        """One line per thing not obtained, for /diagnostics."""
        out = []
        if not self.fifo:
            out.append(f"ignition thread not SCHED_FIFO: {self.fifo_reason}")
        if not self.memlocked:
            out.append(f"memory not locked: {self.memlock_reason}")
        return out


def set_fifo(priority: int = DEFAULT_PRIORITY) -> tuple[bool, str]:
    """SCHED_FIFO at `priority` for the calling thread: (obtained, why or what)."""
    return rt_sched.set_realtime(priority, "fifo")


def lock_memory() -> tuple[bool, str]:
    """mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) for the process: (obtained, why or what)."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name, use_errno=True)
        fn = libc.mlockall
    except (OSError, AttributeError) as exc:
        return False, f"libc mlockall unavailable: {exc}"
    fn.argtypes = [ctypes.c_int]
    fn.restype = ctypes.c_int
    # ONFAULT: a plain mlockall populates every thread's 8 MB stack and every reserved arena (measured:
    # bot_node 82 MB -> 326 MB idle, 868 MB peak in a mission; the Zero has about 420 MB). Touched
    # pages, the flight loop's working set, stay locked all the same.
    if fn(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) == 0:
        return True, (f"mlockall(MCL_CURRENT|MCL_FUTURE|MCL_ONFAULT), RLIMIT_MEMLOCK "
                      f"{_limit_text(resource.RLIMIT_MEMLOCK)}")
    err = ctypes.get_errno()
    if err == errno.EINVAL and fn(MCL_CURRENT | MCL_FUTURE) == 0:  # a kernel before 4.4
        return True, (f"mlockall(MCL_CURRENT|MCL_FUTURE) (no MCL_ONFAULT: every mapping resident), RLIMIT_MEMLOCK "
                      f"{_limit_text(resource.RLIMIT_MEMLOCK)}")
    err = ctypes.get_errno()
    hint = {
        errno.ENOMEM: f"RLIMIT_MEMLOCK ({_limit_text(resource.RLIMIT_MEMLOCK)}) below the process size "
                      "(systemd: LimitMEMLOCK=infinity)",
        errno.EPERM: "no CAP_IPC_LOCK",
    }.get(err, os.strerror(err))
    return False, f"{errno.errorcode.get(err, err)}: {hint}"


def make_realtime(priority: int = DEFAULT_PRIORITY, memlock: bool = True) -> RtStatus:
    """Call on the ignition thread at its start: FIFO for it, memory locked for the process."""
    fifo, fifo_reason = set_fifo(priority)
    if memlock:
        locked, lock_reason = lock_memory()
    else:
        locked, lock_reason = False, "not requested"
    return RtStatus(fifo, priority if fifo else 0, fifo_reason, locked, lock_reason)


@dataclass
class WindowStatus:
    gc_was_enabled: bool
    collected: int
    switch_interval_s: float  # in force inside the window
    previous_switch_interval_s: float


@contextmanager
def ignition_window(switch_interval_s: float = WINDOW_SWITCH_INTERVAL_S) -> Iterator[WindowStatus]:
    """gc collected, then off; the GIL switch interval lowered; both restored on exit."""
    was = gc.isenabled()
    prev = sys.getswitchinterval()
    collected = gc.collect()
    gc.disable()
    sys.setswitchinterval(switch_interval_s)
    try:
        yield WindowStatus(was, collected, sys.getswitchinterval(), prev)
    finally:
        sys.setswitchinterval(prev)
        if was:
            gc.enable()
