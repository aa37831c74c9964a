"""check_patch directly (the CLI's ``patch check`` is only its printer): every rule, edge by edge."""

from __future__ import annotations

import pytest

from showrender.model.patch import Mounting, PatchedFixture, check_patch


def fx(fid: str, address: int, universe: int = 1, light: str | None = None) -> PatchedFixture:
    return PatchedFixture(id=fid, profile="generic/dimmer", universe=universe, address=address, light=light)


def problems(fixtures, footprints, errors=None, lights=None) -> list[str]:
    return [str(p) for p in check_patch(fixtures, footprints, errors, lights)]


def test_a_clean_patch_has_no_problems():
    fixtures = [fx("a", 1), fx("b", 23), fx("c", 1, universe=2)]
    assert problems(fixtures, {"a": 22, "b": 490, "c": 512}) == []   # 23 + 490 - 1 = 512 exactly


@pytest.mark.parametrize("address, ok", [(0, False), (1, True), (512, True), (513, False), (-5, False)])
def test_address_range(address, ok):
    got = problems([fx("a", address)], {"a": 1})
    assert got == ([] if ok else [f"a: address: expected 1..512, found {address}"])


@pytest.mark.parametrize("universe", [0, -1])
def test_universes_are_one_based(universe):
    assert problems([fx("a", 1, universe=universe)], {"a": 1}) == [f"a: universe: universes are 1-based, found {universe}"]


def test_a_footprint_past_512():
    assert problems([fx("a", 500)], {"a": 13}) == []
    assert problems([fx("a", 500)], {"a": 14}) == ["a: address: footprint of 14 from address 500 runs to 513, past 512"]


def test_overlaps_name_the_shared_addresses_and_the_other_fixture():
    fixtures = [fx("a", 1), fx("b", 10), fx("c", 22), fx("d", 1, universe=2)]
    got = problems(fixtures, {"a": 22, "b": 5, "c": 3, "d": 22})
    assert got == ["b: address: universe 1 addresses 10..14 overlap fixture 'a' (1..22)",
                   "c: address: universe 1 addresses 22..22 overlap fixture 'a' (1..22)"]


def test_a_fixture_whose_footprint_is_unknown_is_not_placed():
    # no footprint (profile unreadable): no overlap can be claimed, the reason is reported instead
    got = problems([fx("a", 1), fx("b", 1)], {"a": 10, "b": None}, {"b": "unknown mode 'x' of generic/dimmer"})
    assert got == ["b: mode: unknown mode 'x' of generic/dimmer"]
    got = problems([fx("a", 1)], {"a": None}, {"a": "no such profile file: p.json"})
    assert got == ["a: profile: no such profile file: p.json"]


def test_ids_used_twice():
    assert problems([fx("a", 1), fx("a", 100)], {"a": 1}) == ["a: fixture: fixture id used twice"]


def test_venue_lights_unknown_and_shared():
    fixtures = [fx("a", 1, light="L1"), fx("b", 2, light="L1"), fx("c", 3, light="L9")]
    got = problems(fixtures, {"a": 1, "b": 1, "c": 1}, lights={"L1", "L2"})
    assert got == ["b: light: venue light 'L1' is already driven by fixture 'a'",
                   "c: light: unknown venue light 'L9' (venue has: L1, L2)"]
    # without a venue the light ids are not checked, but two fixtures on one light still are
    got = problems(fixtures, {"a": 1, "b": 1, "c": 1}, lights=None)
    assert got == ["b: light: venue light 'L1' is already driven by fixture 'a'"]


def test_every_problem_of_one_fixture_in_patch_order():
    fixtures = [fx("a", 1, light="L1"), fx("a", 600, universe=0, light="L1")]
    got = problems(fixtures, {"a": 1}, lights={"L1"})
    assert got == ["a: fixture: fixture id used twice", "a: universe: universes are 1-based, found 0",
                   "a: address: expected 1..512, found 600",
                   "a: light: venue light 'L1' is already driven by fixture 'a'"]


def test_mounting_kinds_are_checked():
    assert Mounting("standing").kind == "standing"
    with pytest.raises(ValueError, match="unknown mounting 'sideways'"):
        Mounting("sideways")
