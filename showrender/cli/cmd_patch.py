"""``showrender patch check SHOW``: check a show's patch against its profiles and venue."""

from __future__ import annotations

import sys

import click


@click.group("patch")
def cli() -> None:
    """Fixture patch tools."""


@cli.command("check")
@click.argument("show", type=click.Path(dir_okay=False))
def check(show: str) -> None:
    """Check the patch: of SHOW (addresses, footprints, modes, venue lights).

    Prints one line per problem and exits 1 when there is any.
    """
    from pathlib import Path

    from showrender.errors import ShowrenderError, UnknownMode
    from showrender.formats.show_patch import read_show_patch
    from showrender.formats.venue_json import read_venue_json
    from showrender.model.patch import check_patch
    from showrender.profiles import load_profile

    fixtures, venue, _ = read_show_patch(show)
    base = Path(show).resolve().parent
    footprints, errors = {}, {}
    warnings: list[str] = []
    for fx in fixtures:
        try:
            prof = load_profile(fx.profile, base=base)
        except ShowrenderError as err:
            footprints[fx.id], errors[fx.id] = None, str(err)
            continue
        try:
            footprints[fx.id] = prof.mode(fx.mode).footprint
            if footprints[fx.id] == 0:  # the profile's own warning (GDTF modes with no channels)
                warnings.append(f"{fx.id}: warning: mode {prof.mode(fx.mode).name!r} of {fx.profile} has no DMX "
                                "channels: the fixture is patched but controls nothing")
        except UnknownMode as err:
            footprints[fx.id], errors[fx.id] = None, str(err)
    lights = None
    if venue is not None:
        lights = {light.id for light in read_venue_json(venue).lights}
    problems = check_patch(fixtures, footprints, errors, lights)
    for w in warnings:
        click.echo(f"{show}: {w}", err=True)
    for p in problems:
        click.echo(f"{show}: {p}")
    if problems:
        sys.exit(1)
    universes = sorted({fx.universe for fx in fixtures})
    note = "" if lights is not None else " (no venue: light ids not checked)"
    click.echo(f"patch ok: {len(fixtures)} fixture(s) on universe(s) {', '.join(map(str, universes)) or '-'}{note}")
