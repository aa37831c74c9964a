"""Sequence-number checks of Art-Net and sACN streams, and ArtSync.

One :class:`SequenceTracker` per protocol keeps the last sequence of each
stream (universe, sender). sACN follows E1.31 6.7.2: a packet 0..19
behind the last one is out of order and dropped. Art-Net sequences run
1..255 (0 = not used); Art-Net packets are never dropped here, their
jumps and reorders only counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Hashable

SACN_REORDER_WINDOW = 19
# Art-Net 4: a node leaves synchronous mode 4 s after the last ArtSync
ARTSYNC_TIMEOUT_US = 4_000_000


@dataclass(frozen=True)
class SequenceVerdict:
    keep: bool
    lost: int = 0
    out_of_order: bool = False


class SequenceTracker:
    def __init__(self, protocol: str):
        if protocol not in ("sacn", "artnet"):
            raise ValueError(protocol)
        self.protocol = protocol
        self.last: dict[Hashable, int] = {}

    def check(self, stream: Hashable, seq: int) -> SequenceVerdict:
        if self.protocol == "artnet" and seq == 0:
            return SequenceVerdict(True)
        last = self.last.get(stream)
        if last is None:
            self.last[stream] = seq
            return SequenceVerdict(True)
        diff = (seq - last) % 256
        if self.protocol == "sacn":
            if diff == 0 or diff >= 256 - SACN_REORDER_WINDOW:
                return SequenceVerdict(False, 0, True)
            self.last[stream] = seq
            return SequenceVerdict(True, diff - 1)
        if diff > 128:
            # a late packet: kept, counted, but the stream goes on from the newest one (5, 6,
            # 4, 7 lost nothing; taking 4 as the last counted 5 and 6 lost at 7)
            return SequenceVerdict(True, 0, True)
        self.last[stream] = seq
        # Art-Net wraps 255 -> 1, skipping 0
        return SequenceVerdict(True, max(0, diff - 1 - (1 if seq < last else 0)))


@dataclass
class ArtSyncGate:
    """Art-Net synchronous output, for a recorder.

    Once an ArtSync has been seen, ArtDmx frames are held and released
    stamped with the next ArtSync's time, which is when a synchronous node
    outputs them. Without an ArtSync for 4 s the gate falls back to
    stamping frames on arrival (releasing what it held at their own times).
    """

    synced_at: int | None = None
    held: list = field(default_factory=list)

    def frame(self, t_us: int, item) -> list[tuple[int, object]]:
        if self.synced_at is not None and t_us - self.synced_at > ARTSYNC_TIMEOUT_US:
            out = self.release_unsynced()
            return out + [(t_us, item)]
        if self.synced_at is None:
            return [(t_us, item)]
        self.held.append((t_us, item))
        return []

    def sync(self, t_us: int) -> list[tuple[int, object]]:
        out = [(t_us, item) for _, item in self.held]
        self.held.clear()
        self.synced_at = t_us
        return out

    def release_unsynced(self) -> list[tuple[int, object]]:
        out = list(self.held)
        self.held.clear()
        self.synced_at = None
        return out
