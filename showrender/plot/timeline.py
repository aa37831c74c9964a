"""Channel levels of a recording over time, as a PNG (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

from showrender.model.timeline import Timeline

# Up to this many channels share one plot, each in its own colour of a
# qualitative palette (tab10 holds 10 that stay apart); more get one
# labelled strip each, since no palette keeps 16 or 64 lines apart.
MAX_SHARED = 10
_STRIP_IN = 0.45  # inches of height per strip
_MAX_HEIGHT_IN = 60.0


def plot_channels(tl: Timeline, channels: list[tuple[int, int]], out: str | Path, title: str = "") -> list[dict]:
    """One step line per (universe, channel): x in seconds since the
    recording's first frame (the time of ``timeline info`` and a render),
    y the level 0..255; gap markers are shaded.

    Returns the layout, one entry per channel: ``label`` (``"1/5"``),
    ``axes`` (0-based row) and ``color`` (an RGB hex string), so no two
    channels in one axes share a colour.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_hex

    # the first level frame, as timeline info and a render count (an RDM or text packet before it is no 0)
    t0 = min((f.t_us for f in tl.frames if f.is_levels), default=min((f.t_us for f in tl.frames), default=0))
    by_universe: dict[int, list] = {}
    for f in tl.frames:
        if f.is_levels:
            by_universe.setdefault(f.universe, []).append(f)
    shared = len(channels) <= MAX_SHARED
    rows = 1 if shared else len(channels)
    if shared:
        fig, ax0 = plt.subplots(figsize=(12, 5), dpi=100)
        axes = [ax0]
    else:
        height = min(_MAX_HEIGHT_IN, 1.2 + _STRIP_IN * rows)
        fig, axes = plt.subplots(rows, 1, figsize=(12, height), dpi=100, sharex=True, squeeze=False)
        axes = list(axes[:, 0])
    palette = plt.get_cmap("tab10").colors
    layout = []
    for i, (u, c) in enumerate(channels):
        fs = by_universe.get(u, [])
        xs = [(f.t_us - t0) / 1e6 for f in fs]
        ys = [f.slots[c - 1] if c <= len(f.slots) else 0 for f in fs]
        ax = axes[0] if shared else axes[i]
        color = palette[i % len(palette)] if shared else palette[0]
        ax.step(xs, ys, where="post", linewidth=1, color=color, label=f"{u}/{c}")
        layout.append({"label": f"{u}/{c}", "axes": 0 if shared else i, "color": to_hex(color)})
        if not shared:
            ax.set_ylim(-10, 265)
            ax.set_yticks([])
            ax.set_ylabel(f"{u}/{c}", rotation=0, ha="right", va="center", fontsize="small")
            for side in ("top", "right"):
                ax.spines[side].set_visible(False)
    for ax in axes:
        for g in tl.gaps:
            ax.axvspan((g.start_us - t0) / 1e6, (g.end_us - t0) / 1e6, color="grey", alpha=0.25)
    axes[-1].set_xlabel("time since the first frame (s)")
    if shared:
        axes[0].set_ylabel("level (0-255)")
        axes[0].set_ylim(-5, 260)
        axes[0].legend(loc="upper right", ncol=max(1, len(channels) // 5), fontsize="small")
        axes[0].set_title(title)
    else:
        fig.suptitle(f"{title}  (one strip per universe/channel, level 0-255)".strip())
        # tight_layout over dozens of strips costs seconds; the margins are known
        top = 1 - 0.6 / fig.get_figheight()
        fig.subplots_adjust(left=0.08, right=0.98, top=top, bottom=0.7 / fig.get_figheight(), hspace=0.15)
    if shared:
        fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return layout
