"""dmx/channels: a mode's channels and its footprint split into channel groups for fading."""

from __future__ import annotations

from showrender.dmx.channels import channel_groups, channels_in_mode
from showrender.dmx.model import FixtureModel
from showrender.model.patch import PatchedFixture
from showrender.profiles import load_profile


def groups(key: str, mode: str, universe: int = 1, address: int = 1):
    prof = load_profile(key)
    return channel_groups(PatchedFixture("f", key, universe, address, mode=mode), FixtureModel(prof, mode))


def test_a_16_bit_dimmer_is_one_intensity_group_at_its_address():
    prof = load_profile("generic/dimmer")
    assert [c.key for c in channels_in_mode(prof, prof.mode("16-bit"))] == ["Dimmer"]   # the fine byte folds in
    assert [(g.universe, g.offsets, g.kind) for g in groups("generic/dimmer", "16-bit", 3, 10)] == [
        (3, (9, 10), "intensity")]


def test_every_byte_of_a_footprint_is_in_exactly_one_group():
    prof = load_profile("generic/moving-spot")
    mode = prof.modes[-1]
    gs = groups("generic/moving-spot", mode.name, 2, 101)
    offsets = sorted(o for g in gs for o in g.offsets)
    assert offsets == list(range(100, 100 + mode.footprint))
    kinds = {g.offsets: g.kind for g in gs}
    assert kinds[(101, 102)] == "intensity" and kinds[(103, 104)] == "fade"            # dimmer, 16-bit pan
    assert kinds[(100,)] == "snap"                                                    # the shutter snaps


def test_a_raw_block_snaps_every_byte():
    gs = groups("generic/raw-5", "5 channels", 1, 508)
    assert [(g.offsets, g.kind) for g in gs] == [((o,), "snap") for o in range(507, 512)]
