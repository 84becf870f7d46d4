"""The launcher's link endpoint: receive, de-duplicate, repair, acknowledge; sign and send commands.

`GroundLink.poll()` reads every waiting datagram and returns `GroundEvents`: each stored-APID
telemetry packet exactly once (`Received.live` is False for a packet that arrives after a later
one on its APID, i.e. a repaired or reordered one), verified acks, completed files. Gaps in a
stored APID's counts (including a tail gap the bot's signed heartbeat reveals) are asked for
again every `repair_period_s` until they arrive. Commands are signed here with counters from
`CounterSource`, sent, resent every `command_retry_s` with identical bytes (the bot answers a
retransmission with its cached ack), and resolved by the bot's signed ack or by their deadline.

Commands go to the address authentic packets (acks, heartbeats) last came from, or to the
configured bot address until then: behind a carrier NAT the bot's address is only known that way.
The other way round, a signed hello (an empty retransmission request) every `hello_period_s`
shows the bot where the launcher is, so the launcher may listen on any port (tests use port 0).
"""

from __future__ import annotations

import errno
import socket
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from spacepackets.ccsds.spacepacket import PacketType

from speer_common.link.auth import CounterSource, LinkKey, ReplayGuard, open_signed
from speer_common.link.commands import (
    MAX_RETRANSMIT_RANGES,
    Ack,
    Command,
    RetransmitRequest,
    command_packet,
    decode_ack,
    retransmit_packet,
)
from speer_common.link.errors import LinkError, ReplayError
from speer_common.link.files import CfdpConfig, FileReceiver, ReceivedFile
from speer_common.link.packets import (
    APID_ACK,
    APID_CFDP,
    APID_COMMAND,
    APID_LINK_CONTROL,
    APID_LINK_STATUS,
    MAX_DATAGRAM,
    STORED_APIDS,
    TM_APIDS,
    ImuSample,
    LinkStatus,
    RateSample,
    SequenceCounters,
    StateReport,
    decode_link_status,
    decode_telemetry,
    frame,
    telemetry_count,
    unframe,
)


@dataclass(frozen=True)
class GroundLinkConfig:
    download_dir: Path
    bind_host: str = "0.0.0.0"
    bind_port: int = 47000  # 0 = any free port (tests)
    bot_host: str = "127.0.0.1"  # until an authentic packet says otherwise
    bot_port: int = 47001
    command_retry_s: float = 0.25
    repair_period_s: float = 0.5
    hello_period_s: float = 1.0  # signed keep-alive to the bot: it follows the launcher's address
    repair_requests_per_period: int = 8  # x 64 ranges each
    max_missing: int = 500_000  # per APID; older gaps are given up (counted) beyond this
    cfdp: CfdpConfig = field(default_factory=CfdpConfig)


@dataclass(frozen=True)
class Received:
    apid: int
    count: int  # full packet count on its APID
    live: bool  # newest on its APID when it arrived (False: repaired or reordered)
    payload: StateReport | ImuSample | RateSample
    seq_count: int


@dataclass(frozen=True)
class CommandResult:
    counter: int
    command: Command
    ack: Ack | None  # None: timed out
    round_trip_s: float


@dataclass
class GroundEvents:
    telemetry: list[Received] = field(default_factory=list)
    results: list[CommandResult] = field(default_factory=list)
    files: list[ReceivedFile] = field(default_factory=list)
    link_status: LinkStatus | None = None


@dataclass
class _Pending:
    command: Command
    raw: bytes
    sent_at: float
    next_retry: float
    deadline: float


class _ApidTrack:
    """Which counts arrived on one APID: the highest one and the set still missing below it."""

    def __init__(self) -> None:
        self.highest = -1
        self.missing: set[int] = set()

    def see(self, n: int, max_missing: int) -> tuple[bool, bool, int]:
        """-> (new, live, dropped): new=False for a duplicate; dropped = gaps given up."""
        if n > self.highest:
            dropped = self.extend_to(n, max_missing)
            self.highest = n
            return True, True, dropped
        if n in self.missing:
            self.missing.discard(n)
            return True, False, 0
        return False, False, 0

    def extend_to(self, n: int, max_missing: int) -> int:
        """Mark highest+1 .. n-1 missing (n exclusive); returns how many were given up."""
        gap = range(self.highest + 1, n)
        self.missing.update(gap[-max_missing:])
        dropped = max(0, len(gap) - max_missing)
        while len(self.missing) > max_missing:
            self.missing.discard(min(self.missing))
            dropped += 1
        return dropped

    def ranges(self, limit: int) -> list[tuple[int, int]]:
        out: list[tuple[int, int]] = []
        for n in sorted(self.missing):
            if out and out[-1][1] == n:
                out[-1] = (out[-1][0], n + 1)
            else:
                if len(out) == limit:
                    break
                out.append((n, n + 1))
        return out


class GroundLink:
    def __init__(self, key: LinkKey, config: GroundLinkConfig, clock: Callable[[], float] = time.monotonic) -> None:
        self.key = key
        self.cfg = config
        self.clock = clock
        self.stats: Counter[str] = Counter()
        self.counters = CounterSource()
        self._control_counters = CounterSource()
        self._heartbeat_guard = ReplayGuard()
        self._seq = SequenceCounters()
        self._tracks = {a: _ApidTrack() for a in STORED_APIDS}
        self._pending: dict[int, _Pending] = {}
        self._next_repair = clock()
        self._next_hello = clock()
        self.bot_address = (config.bot_host, config.bot_port)
        self.last_heard_s: float | None = None
        self.last_status: LinkStatus | None = None
        self.files = FileReceiver(config.download_dir, config.cfdp, clock=clock, counts=self.stats)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.sock.bind((config.bind_host, config.bind_port))
        self.sock.setblocking(False)

    @property
    def local_port(self) -> int:
        return int(self.sock.getsockname()[1])

    def new_bot(self) -> int:
        """The operator loaded another bot: forget the last one's telemetry counts, heartbeat counter
        and unacknowledged commands (the new bot's counts start again at 0 and its heartbeats at its
        own boot number). An operator action, never inferred from packets: a replayed old heartbeat
        must not be able to reset the session. Returns the commands dropped unacknowledged."""
        dropped = len(self._pending)
        self._pending.clear()
        self._heartbeat_guard = ReplayGuard()
        self._tracks = {a: _ApidTrack() for a in STORED_APIDS}
        self.last_heard_s, self.last_status = None, None
        self.stats["new_bot_sessions"] += 1
        return dropped

    def missing(self, apid: int) -> int:
        return len(self._tracks[apid].missing)

    # ---- commands ----------------------------------------------------------------------------

    def submit(self, make: Callable[[int], Command], timeout_s: float) -> int:
        """Sign `make(counter)` with a fresh counter, send it, resend until acked or timeout_s."""
        counter = self.counters.next()
        cmd = make(counter)
        if cmd.counter != counter:
            raise ValueError("command built with another counter than the one given")
        raw = command_packet(self.key, self._seq.take(APID_COMMAND), cmd)
        now = self.clock()
        self._pending[counter] = _Pending(cmd, raw, now, now + self.cfg.command_retry_s, now + timeout_s)
        self._send(raw)
        self.stats["commands_sent"] += 1
        return counter

    @property
    def pending_commands(self) -> int:
        return len(self._pending)

    # ---- receive -----------------------------------------------------------------------------

    def poll(self) -> GroundEvents:
        ev = GroundEvents()
        while True:
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                break
            except OSError as exc:
                self.stats[f"recv_error_{errno.errorcode.get(exc.errno or 0, 'other')}"] += 1
                continue
            try:
                self._handle(data, addr, ev)
            except LinkError as exc:
                self.stats[exc.kind] += 1
                self.stats["rejected_total"] += 1
        now = self.clock()
        for counter, p in list(self._pending.items()):
            if now >= p.deadline:
                del self._pending[counter]
                self.stats["commands_timed_out"] += 1
                ev.results.append(CommandResult(counter, p.command, None, now - p.sent_at))
            elif now >= p.next_retry:
                p.next_retry = now + self.cfg.command_retry_s
                self.stats["commands_resent"] += 1
                self._send(p.raw)
        if now >= self._next_repair:
            self._next_repair = now + self.cfg.repair_period_s
            self._request_repairs()
        if now >= self._next_hello:
            self._next_hello = now + self.cfg.hello_period_s
            hello = RetransmitRequest(self._control_counters.next(), STORED_APIDS[0], [])
            self._send(retransmit_packet(self.key, self._seq.take(APID_LINK_CONTROL), hello))
        for pdu in self.files.poll():
            self._send(frame(PacketType.TC, APID_CFDP, self._seq.take(APID_CFDP), pdu))
        ev.files.extend(self.files.take_received())
        return ev

    def _handle(self, data: bytes, addr: tuple[str, int], ev: GroundEvents) -> None:
        f = unframe(data, accept=TM_APIDS)
        if f.packet_type != PacketType.TM:
            raise LinkError("command packet sent to the launcher")
        self.last_heard_s = self.clock()
        if f.apid in self._tracks:
            n = telemetry_count(f)
            payload = decode_telemetry(f)
            new, live, dropped = self._tracks[f.apid].see(n, self.cfg.max_missing)
            self.stats["gaps_given_up"] += dropped
            if not new:
                self.stats["duplicates_dropped"] += 1
                return
            self.stats["repaired" if not live else "received_live"] += 1
            ev.telemetry.append(Received(f.apid, n, live, payload, f.seq_count))
            return
        if f.apid == APID_CFDP:
            self.files.handle_pdu(f.data)
            for pdu in self.files.poll():
                self._send(frame(PacketType.TC, APID_CFDP, self._seq.take(APID_CFDP), pdu))
            return
        counter, rest = open_signed(self.key, f)
        if f.apid == APID_LINK_STATUS:
            status = decode_link_status(rest)
            try:
                self._heartbeat_guard.accept(counter)
            except ReplayError:
                self.stats["stale_heartbeat"] += 1
                return
            self.bot_address = addr
            self.last_status = ev.link_status = status
            for apid, sent in status.sent.items():
                track = self._tracks.get(apid)
                if track is not None and sent - 1 > track.highest:
                    self.stats["gaps_given_up"] += track.extend_to(sent, self.cfg.max_missing)
                    track.highest = sent - 1
            return
        if f.apid == APID_ACK:
            ack = decode_ack(counter, rest)
            self.bot_address = addr
            p = self._pending.pop(counter, None)
            if p is None:
                self.stats["acks_unmatched"] += 1
                return
            if ack.kind != p.command.kind:
                raise LinkError(f"ack of kind {ack.kind.name} for a {p.command.kind.name} command")
            self.stats["acks"] += 1
            ev.results.append(CommandResult(counter, p.command, ack, self.clock() - p.sent_at))

    def _request_repairs(self) -> None:
        """Ask for the oldest gaps first, up to `repair_requests_per_period` requests per APID."""
        per = MAX_RETRANSMIT_RANGES
        for apid, track in self._tracks.items():
            if not track.missing:
                continue
            ranges = track.ranges(per * self.cfg.repair_requests_per_period)
            for i in range(0, len(ranges), per):
                req = RetransmitRequest(self._control_counters.next(), apid, ranges[i : i + per])
                self._send(retransmit_packet(self.key, self._seq.take(APID_LINK_CONTROL), req))
                self.stats["repair_requests"] += 1

    def _send(self, raw: bytes) -> None:
        try:
            self.sock.sendto(raw, self.bot_address)
        except OSError as exc:
            self.stats[f"send_error_{errno.errorcode.get(exc.errno or 0, 'other')}"] += 1

    def close(self) -> None:
        self.sock.close()

