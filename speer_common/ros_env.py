"""A ROS domain of this run's own, so a simulated mission never talks to anything else on the machine.

Why a lock file: two `make sim` (or a CI suite and a sim) on one machine must not share a domain;
ids stay within 1-100 (higher ones collide with Linux ephemeral ports, ENVIRONMENT.md).
"""

from __future__ import annotations

import fcntl
import os
from typing import IO

_LOCKS: list[IO[str]] = []


def claim_domain_id(prefix: str = "speer-test-ros-domain") -> int:
    """Lock the first free domain in 1-100 for this process (released at exit) and return it."""
    for k in range(100):
        domain = 1 + (os.getpid() + k) % 100
        fh = open(f"/tmp/{prefix}-{domain}.lock", "w")  # noqa: SIM115 - held until the process exits
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            continue
        _LOCKS.append(fh)
        return domain
    raise RuntimeError("no free ROS domain id in 1-100")


def isolate(domain_id: int | None = None) -> int:
    """Put this process (and its children) on its own localhost-only domain; returns the id."""
    domain = claim_domain_id() if domain_id is None else domain_id
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    return domain
