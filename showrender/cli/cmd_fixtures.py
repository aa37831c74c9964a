"""``showrender fixtures``: show and list fixture profiles."""

from __future__ import annotations

import json

import click


@click.group("fixtures")
def cli() -> None:
    """Fixture profiles (built-in keys, OFL JSON, GDTF, QLC+ .qxf)."""


@cli.command("list")
def list_cmd() -> None:
    """List the built-in profiles."""
    from showrender.profiles import builtin_keys, load_builtin

    for key in builtin_keys():
        prof = load_builtin(key)
        modes = ", ".join(f"{_mode_label(m)} ({m.footprint})" for m in prof.modes)
        click.echo(f"{key:<24} {prof.manufacturer} {prof.name}: {modes}")


def _mode_label(mode) -> str:
    """A mode's name with the short name it also answers to (``mode: standard`` in a patch)."""
    short = mode.short_name
    return f"{mode.name} [{short}]" if short and short != mode.name else mode.name


def profile_json(prof, mode_name: str | None = None) -> dict:
    """The ``fixtures show --json`` document (offsets 1-based)."""
    modes = prof.modes if mode_name is None else (prof.mode(mode_name),)
    out = {"name": prof.name, "manufacturer": prof.manufacturer, "format": prof.format, "modes": []}
    for m in modes:
        chans = []
        for mc in m.channels:
            if mc.channel is None:
                chans.append({"offset": mc.offset + 1, "name": mc.name, "attribute": "NoFunction"})
                continue
            ch = prof.channels[mc.channel]
            attr = ch.attribute
            if mc.switch_alias:
                attr = " | ".join(prof.channels[_base(prof, t)].attribute for t in mc.switch_targets)
                attr = f"switched by {mc.switch_controller}: {attr}"
            if mc.byte:
                attr = f"{attr} ({'fine' if mc.byte == 1 else 'ultra fine'})"
            chans.append({"offset": mc.offset + 1, "name": mc.name, "attribute": attr})
        out["modes"].append({"name": m.name, "short_name": m.short_name, "footprint": m.footprint,
                             "channels": chans})
    p = prof.physical
    out["physical"] = {"lumens": p.lumens, "color_temperature_k": p.color_temperature_k,
                       "lens_deg": list(p.lens_deg) if p.lens_deg else None,
                       "pan_range_deg": p.pan_range_deg, "tilt_range_deg": p.tilt_range_deg}
    return out


def _base(prof, key: str) -> str:
    if key in prof.channels:
        return key
    for ch in prof.channels.values():
        if key in ch.fine_keys:
            return ch.key
    return key


@cli.command("show")
@click.argument("path_or_key")
@click.option("--mode", "mode_name", default=None, help="Only this mode (name or short name).")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
def show(path_or_key: str, mode_name: str | None, as_json: bool) -> None:
    """Name, manufacturer and modes of a profile, with each mode's channels in order."""
    from showrender.dmx.model import FixtureModel
    from showrender.errors import ShowrenderError, UnknownMode
    from showrender.profiles import load_profile

    prof = load_profile(path_or_key)
    try:
        doc = profile_json(prof, mode_name)
    except UnknownMode as err:
        raise ShowrenderError(f"{path_or_key}: mode: {err}") from None
    if as_json:
        click.echo(json.dumps(doc, indent=2))
        return
    click.echo(f"{prof.manufacturer} {prof.name}  [{prof.format}]")
    for m in doc["modes"]:
        also = f" (also {m['short_name']!r})" if m["short_name"] and m["short_name"] != m["name"] else ""
        click.echo(f"mode {m['name']!r}{also}: {m['footprint']} DMX address(es)")
        for c in m["channels"]:
            click.echo(f"  {c['offset']:>3}  {c['name']:<32} {c['attribute']}")
    names = [m["name"] for m in doc["modes"]]
    for w in FixtureModel(prof, names[0]).warnings:
        click.echo(f"warning: {w}", err=True)
