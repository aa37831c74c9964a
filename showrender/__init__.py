"""showrender: cue-list batch renderer and show-file validator for concert lighting.

The public Python surface (``dir(showrender)`` lists it)::

    import showrender
    venue = showrender.load_venue("venues/demo")
    image = showrender.render_look(venue, "venues/demo/looks/fog-gobo.json")   # (H, W, 3) linear
    showrender.save_exr("fog-gobo.exr", image)
    showrender.save_preview("fog-gobo.png", image)                            # tone-mapped sRGB
    images = showrender.render_looks(venue, ["venues/demo/looks/warm-wash.json",
                                             "venues/demo/looks/side-light.json"])  # (N, H, W, 3)

Functions:
    load_venue(path): a venue folder (``venue.json`` and its EXR passes).
    render_look(venue, look, device="cpu", fog_steps=None, seed=0): one look.
    render_looks(venue, looks, device="cpu", ...): N looks in batched kernel calls.
    save_exr(path, image, full_float=False, compression="zip"): a linear EXR.
    save_preview(path, image, exposure_ev="auto"): a display PNG.
    ShowrenderError: the one exception for a user's mistake (a bad file, a missing GPU).
"""

from __future__ import annotations

from showrender.version import __version__

_LAZY = ("load_venue", "render_look", "render_looks", "save_exr", "save_preview")

__all__ = ["__version__", *_LAZY, "ShowrenderError"]

from showrender.errors import ShowrenderError


def __getattr__(name: str):
    # torch is imported only when rendering is asked for, so the CLI's help
    # and the format readers start quickly.
    if name in _LAZY:
        from showrender.pipeline import render

        return getattr(render, name)
    raise AttributeError(f"module 'showrender' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
