"""Art-Net and sACN UDP listeners."""

from __future__ import annotations

import errno
import socket
import struct
import sys

from showrender.model.timeline import Count, Frame
from showrender.protocols import artnet, sacn
from showrender.protocols.sequence import ArtSyncGate, SequenceTracker


# Linux: each datagram carries the socket's running count of datagrams the
# kernel dropped for want of buffer space (socket(7)); not in the socket module.
SO_RXQ_OVFL = getattr(socket, "SO_RXQ_OVFL", 40 if sys.platform.startswith("linux") else None)
# A burst of a few thousand full Art-Net/sACN packets fits (the kernel caps it at net.core.rmem_max).
RECEIVE_BUFFER = 8 << 20
_DROPS = struct.Struct("=I")


class PortInUse(OSError):
    """The UDP port is held by another program (a second recorder, a desk, olad)."""


def _socket(bind: str, port: int) -> tuple[socket.socket, bool]:
    """A bound non-blocking UDP socket, and whether it reports kernel drops.

    No SO_REUSEADDR: with it a second recorder on the same port binds too
    and, on Linux, takes every unicast packet while the first records
    nothing, silently. Without it the second bind fails and says why.
    """
    family = socket.AF_INET6 if ":" in bind else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        if family == socket.AF_INET:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
        except OSError:
            pass  # the default buffer still works; drops are counted below
        drops = False
        if SO_RXQ_OVFL is not None:
            try:
                sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
                drops = True
            except OSError:
                pass
        try:
            sock.bind((bind, port))
        except OSError as err:
            if err.errno == errno.EADDRINUSE:
                raise PortInUse(err.errno, f"UDP port {port} on {bind} is already in use by another program "
                                "(a second recorder, a desk or olad); stop it or record on another port") from None
            raise
        sock.setblocking(False)
        return sock, drops
    except BaseException:
        sock.close()
        raise


class _UdpSource:
    def __init__(self, bind: str, port: int, universes: set[int] | None):
        self.universes = universes
        self.sock, self._reports_drops = _socket(bind, port)
        self._kernel_drops = 0  # the socket's running drop count, last seen
        self.port = self.sock.getsockname()[1]
        self.status = f"listening on {bind}:{self.port}"
        self.warnings: list[str] = []

    def fileno(self) -> int | None:
        return self.sock.fileno()

    def poll(self, now_us: int) -> list:
        return []

    def read(self, now_us: int) -> list:
        out: list = []
        for _ in range(1000):  # bounded: other sources get their turn
            try:
                if self._reports_drops:
                    data, ancillary, _, addr = self.sock.recvmsg(2048, socket.CMSG_SPACE(_DROPS.size))
                else:
                    (data, addr), ancillary = self.sock.recvfrom(2048), ()
            except BlockingIOError:
                break
            except OSError as err:
                if err.errno in (errno.EAGAIN, errno.EINTR):
                    break
                raise
            for level, kind, value in ancillary:
                if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(value) >= _DROPS.size:
                    total = _DROPS.unpack_from(value)[0]
                    lost = (total - self._kernel_drops) & 0xFFFFFFFF
                    self._kernel_drops = total
                    if lost:
                        # datagrams that never reached us: the receive buffer was full
                        out.append(Count(now_us, "socket_overflow", lost))
            out += self.packet(now_us, data, addr[0])
        return out

    def wanted(self, universe: int) -> bool:
        return self.universes is None or universe in self.universes

    def close(self) -> None:
        self.sock.close()


class ArtnetSource(_UdpSource):
    """ArtDmx into frames (universe = Port-Address + 1), ArtSync honoured
    (see :class:`~showrender.protocols.sequence.ArtSyncGate`), sequence
    jumps counted, other opcodes counted and skipped."""

    name = "artnet"

    def __init__(self, bind: str = "0.0.0.0", port: int = artnet.ARTNET_PORT, universes: set[int] | None = None):
        super().__init__(bind, port, universes)
        self.seq = SequenceTracker("artnet")
        self.gates: dict[str, ArtSyncGate] = {}

    def packet(self, now: int, data: bytes, src: str) -> list:
        if not artnet.is_artnet(data):
            return [Count(now, "not_artnet")]
        try:
            pkt = artnet.parse_artnet(data)
        except ValueError:
            return [Count(now, "malformed")]
        gate = self.gates.setdefault(src, ArtSyncGate())
        if isinstance(pkt, artnet.ArtSync):
            return [Count(now, "artsync")] + [f for _, f in self._stamp(gate.sync(now))]
        if isinstance(pkt, artnet.ArtOther):
            return [Count(now, f"skipped {pkt.name}")]
        if not self.wanted(pkt.universe):
            return []
        source = f"artnet:{src}"
        out: list = []
        verdict = self.seq.check((pkt.universe, source), pkt.sequence)
        if verdict.out_of_order:
            out.append(Count(now, "out_of_order", 1, pkt.universe))
        if verdict.lost:
            out.append(Count(now, "sequence_lost", verdict.lost, pkt.universe))
        frame = Frame(now, pkt.universe, pkt.slots, 0, source, None, pkt.sequence or None)
        return out + [f for _, f in self._stamp(gate.frame(now, frame))]

    @staticmethod
    def _stamp(released):
        from dataclasses import replace

        return [(t, replace(f, t_us=t)) for t, f in released]


class SacnSource(_UdpSource):
    """E1.31 data packets into frames with priority and sequence; packets
    0..19 behind are dropped (E1.31 6.7.2), preview data and terminated
    streams kept out and counted. With a universe filter, joins the
    multicast group of each universe (on ``interface``, default any)."""

    name = "sacn"

    def __init__(self, bind: str = "0.0.0.0", port: int = sacn.SACN_PORT, universes: set[int] | None = None,
                 interface: str = "0.0.0.0"):
        super().__init__(bind, port, universes)
        self.seq = SequenceTracker("sacn")
        self.joined: list[str] = []
        for u in sorted(universes or ()):
            group = sacn.multicast_group(u)
            mreq = struct.pack("4s4s", socket.inet_aton(group), socket.inet_aton(interface))
            try:
                self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
                self.joined.append(group)
            except OSError as err:
                self.warnings.append(f"sACN universe {u}: cannot join {group} ({err.strerror}); unicast only")

    def packet(self, now: int, data: bytes, src: str) -> list:
        if not sacn.is_sacn(data):
            return [Count(now, "not_sacn")]
        try:
            pkt = sacn.parse_sacn(data)
        except ValueError:
            return [Count(now, "malformed")]
        if isinstance(pkt, sacn.SacnExtended):
            return [Count(now, f"sacn {pkt.name}")]
        if not self.wanted(pkt.universe):
            return []
        source = sacn.source_id(pkt)
        verdict = self.seq.check((pkt.universe, source), pkt.sequence)
        if verdict.out_of_order:
            return [Count(now, "out_of_order", 1, pkt.universe)]
        out: list = []
        if verdict.lost:
            out.append(Count(now, "sequence_lost", verdict.lost, pkt.universe))
        if pkt.preview:
            return out + [Count(now, "sacn_preview", 1, pkt.universe)]
        if pkt.terminated:
            return out + [Count(now, "sacn_terminated", 1, pkt.universe)]
        return out + [Frame(now, pkt.universe, pkt.slots, pkt.start_code, source, pkt.priority, pkt.sequence)]
