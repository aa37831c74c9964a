"""Which channels a fixture's mode uses and how each of its DMX bytes fades.

Two questions three layers ask of a patched fixture: the channels of its
mode in slot order (the encoder, the DMX checks, the importers) and its
footprint split into channel groups, each classified for playback
(``intensity``, ``fade``, ``snap``). Plain functions of the profile, the
mode and the patch address; no files, no torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from showrender.model.fixture import Channel, FixtureProfile, Mode
from showrender.model.patch import PatchedFixture

if TYPE_CHECKING:  # the model imports this module: only the type, not the class, is needed here
    from showrender.dmx.model import FixtureModel

# Capability types whose value moves smoothly between cues on the move time.
FADING_TYPES = frozenset({"Pan", "Tilt", "ColorIntensity", "ColorTemperature", "Zoom", "BeamAngle", "Iris", "Frost",
                          "Focus", "WheelSlotRotation", "WheelRotation", "PrismRotation"})


@dataclass(frozen=True)
class ChannelGroup:
    """The bytes of one channel in the universe (0-based slot offsets, coarse first)
    and how it fades: ``intensity`` (up/down times), ``fade`` (move time) or ``snap``."""

    universe: int
    offsets: tuple[int, ...]
    kind: str


def fine_channel_owners(profile: FixtureProfile) -> dict[str, tuple[str, int]]:
    """Fine channel key -> (coarse channel key, byte significance: 1 fine, 2 ultra fine)."""
    out: dict[str, tuple[str, int]] = {}
    for ch in profile.channels.values():
        for i, f in enumerate(ch.fine_keys):
            out[f] = (ch.key, i + 1)
    return out


def channels_in_mode(profile: FixtureProfile, mode: Mode,
                     fine_of: dict[str, tuple[str, int]] | None = None) -> list[Channel]:
    """The (coarse) channels ``mode`` uses, in the order of their first slot; a
    switching slot contributes each of its targets. ``fine_of`` is
    :func:`fine_channel_owners` of ``profile`` when the caller already has it."""
    if fine_of is None:
        fine_of = fine_channel_owners(profile)
    keys: list[str] = []
    for mc in mode.channels:
        for k in ((mc.channel,) if mc.switch_alias is None else mc.switch_targets):
            k = fine_of.get(k, (k, 0))[0] if k else None
            if k and k not in keys:
                keys.append(k)
    return [profile.channels[k] for k in keys]


def channel_groups(fx: PatchedFixture, model: FixtureModel) -> list[ChannelGroup]:
    """Every byte of ``fx``'s footprint in exactly one group, classified for fading.

    Intensity channels (``Intensity``, or a colour emitter of a fixture with
    no dimmer) fade on the up/down times, continuous attributes on the move
    time, wheel slots, strobe and everything else snap; a slot no channel
    claims is a one-byte ``snap`` group.
    """
    chans = channels_in_mode(model.profile, model.mode)
    has_dimmer = any(c.type == "Intensity" for ch in chans for c in ch.capabilities)
    groups, used = [], set()
    for ch in chans:
        offs = model.mode.bytes_of(ch.key)
        if not offs or any(o in used for o in offs):
            continue
        types = {c.type for c in ch.capabilities}
        if "Intensity" in types or ("ColorIntensity" in types and not has_dimmer):
            kind = "intensity"
        elif types & FADING_TYPES and not types & {"WheelSlot", "ShutterStrobe"}:
            kind = "fade"
        else:
            kind = "snap"
        used.update(offs)
        groups.append(ChannelGroup(fx.universe, tuple(fx.address - 1 + o for o in offs), kind))
    for o in range(model.mode.footprint):
        if o not in used:
            groups.append(ChannelGroup(fx.universe, (fx.address - 1 + o,), "snap"))
    return groups
