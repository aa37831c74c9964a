"""The check report: a terminal table grouped by cue, JSON, and a self-contained HTML page.

JSON (``--json FILE``), stable: ``{"show", "venue", "problems": [{"kind",
"severity", "cue", "start_s", "end_s", "fixture", "mark", "measured",
"limit", "frame"}], "summary"}`` (docs/checks.md).

HTML (``--html DIR``): ``DIR/index.html`` with every image embedded as a
data URI (one file to mail or open): per problem a thumbnail of the worst
frame (the mark circled, the clipped area or flashing area boxed), and one
plot per mark of its lux over the show with the threshold (matplotlib).
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np

from showrender.checks.problems import Problem, severity_rank
from showrender.checks.run import CheckReport
from showrender.formats.atomic import write_text_atomic

_STYLE = {"error": "bold red", "warning": "yellow", "info": "cyan"}


def _time(s: float) -> str:
    m, sec = divmod(max(0.0, s), 60.0)
    h, m = divmod(int(m), 60)
    return f"{h}:{m:02d}:{sec:06.3f}" if h else f"{m}:{sec:06.3f}"


def print_report(report: CheckReport, console=None) -> None:
    """One table per cue (problems without a cue last), one line per problem, then a summary."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    groups: dict[str | None, list[Problem]] = {}
    for p in report.problems:
        groups.setdefault(p.cue, []).append(p)
    labels = {s.cue: s.label for s in report.states.cues}
    ordered = sorted(groups.items(), key=lambda kv: (kv[0] is None, kv[1][0].start_s))
    if not console.is_terminal:
        # A log, a pipe or a file: one problem per line, never wrapped, so grep
        # and a CI log read it whole (rich would wrap at 80 columns).
        for cue, items in ordered:
            for p in items:
                where = ", ".join(x for x in (p.mark, p.fixture) if x) or "-"
                cue_text = f"cue {cue}" if cue is not None else "whole show"
                console.print(f"{p.severity}  {cue_text}  {p.kind}  {_time(p.start_s)}-{_time(p.end_s)}  "
                              f"{where}  {p.message}", markup=False, soft_wrap=True)
    for cue, items in ordered if console.is_terminal else ():
        title = f"cue {cue}" + (f" - {labels[cue]}" if labels.get(cue) else "") if cue is not None else "whole show"
        table = Table(title=title, title_justify="left", show_lines=False, expand=False)
        for col in ("severity", "kind", "time", "where", "problem"):
            table.add_column(col, overflow="fold")
        for p in items:
            where = ", ".join(x for x in (p.mark, p.fixture) if x) or "-"
            table.add_row(f"[{_STYLE[p.severity]}]{p.severity}[/]", p.kind,
                          f"{_time(p.start_s)}-{_time(p.end_s)}", where, p.message)
        console.print(table)
    s = report.summary()
    sev = s["by_severity"]
    console.print(f"{report.show} in {report.venue}: {s['frames']} frames ({_time(s['duration_s'])}), "
                  f"{s['cues']} cues: [bold red]{sev['error']} errors[/], [yellow]{sev['warning']} warnings[/], "
                  f"[cyan]{sev['info']} notes[/]" if report.problems else
                  f"{report.show} in {report.venue}: {s['frames']} frames, {s['cues']} cues: no problems",
                  soft_wrap=not console.is_terminal)
    for line in tour_lines(report):
        console.print(line, markup=False, soft_wrap=not console.is_terminal)
    for w in report.warnings:
        console.print(f"[dim]note: {w}[/]", soft_wrap=not console.is_terminal)


def tour_lines(report: CheckReport) -> list[str]:
    """The tour comparison (``--venue``) as plain lines, empty without one."""
    t = report.tour
    if t is None:
        return []
    out = [f"tour: {report.venue} against home venue {t['home_venue']}: "
           f"{len(t['new'])} new problem(s), {len(t['gone'])} gone"]
    for mark, v in t["marks"].items():
        out.append(f"  {mark}: lowest lux where required {v['home_min_lux']:.0f} at home, "
                   f"{v['away_min_lux']:.0f} here")
    for label, items in (("new", t["new"]), ("gone", t["gone"])):
        for p in items:
            where = ", ".join(x for x in (p["mark"], p["fixture"]) if x) or "-"
            out.append(f"  {label}: {p['kind']} in cue {p['cue'] or '-'} ({where})")
    return out


def write_json(report: CheckReport, path: str | Path) -> None:
    write_text_atomic(path, json.dumps(report.to_json(), indent=1) + "\n")


def _png_uri(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _thumbnail(report: CheckReport, venue, p: Problem, width: int = 320) -> str | None:
    """A data URI of the problem's worst frame with its mark circled and its box drawn."""
    if p.frame is None or p.kind in ("dmx_gap", "unpatched_data", "reserved_value", "no_data", "never_lit"):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    from showrender.checks.images import reduce_venue
    from showrender.checks.lux import project
    from showrender.pipeline.display import to_display
    from showrender.pipeline.render import render_looks

    import torch

    if report.scan is not None:  # the image checks' one-light renders: no new rendering
        from showrender.checks.images import frame_image

        small, k = report.scan.small, report.scan.factor
        rgb = frame_image(report.scan, report.states, p.frame).numpy()
    else:
        small, k = reduce_venue(venue, min(1.0, width / venue.width))
        rgb = render_looks(small, [report.states.look(p.frame)], fog_steps=report.config.images.fog_steps)[0]
    img = to_display(rgb, report.states.exposure_ev)
    fig = plt.figure(figsize=(small.width / 90, small.height / 90))
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(img, interpolation="nearest")
    ax.set_axis_off()
    box = p.detail.get("box") if p.detail else None
    if box:
        x0, y0, x1, y1 = (v / k for v in box)
        ax.add_patch(Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0, y1 - y0, fill=False, ec="#ff00ff", lw=2))
    marks = [m for m in venue.spec.marks if m.name == p.mark]
    for m in marks:
        pts = torch.tensor([m.position, [m.position[0] + m.radius, m.position[1], m.position[2]]], dtype=torch.float64)
        col, row, depth = project(pts, venue.spec.camera)
        if float(depth[0]) > 0:
            cx, cy = float(col[0]) / k - 0.5, float(row[0]) / k - 0.5
            r = max(3.0, float(abs(col[1] - col[0])) / k)
            ax.add_patch(Circle((cx, cy), r, fill=False, ec="#00ffff", lw=2))
    uri = _png_uri(fig)
    plt.close(fig)
    return uri


def _lux_plots(report: CheckReport) -> list[tuple[str, str]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lux = report.lux
    if lux is None or not lux.marks:
        return []
    limits = {r.mark: r.min_lux for r in report.config.marks.requirements}
    out = []
    for m, name in enumerate(lux.marks):
        fig = _lux_figure(report, m, name, limits)
        out.append((name, _png_uri(fig)))
        plt.close(fig)
    return out


def _lux_figure(report: CheckReport, m: int, name: str, limits: dict):
    """The plot of mark ``m``'s lux over the show: both receivers, its min_lux, a labelled line
    at each cue's GO."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lux = report.lux
    t = np.arange(report.states.frames) / report.states.fps
    step = max(1, t.size // 4000)  # a plot line needs no more points than pixels
    fig, ax = plt.subplots(figsize=(8, 2.4))
    ax.plot(t[::step], lux.total[::step, m, 0], lw=1, label="horizontal")
    ax.plot(t[::step], lux.total[::step, m, 1], lw=1, label="vertical (face)")
    if name in limits:
        ax.axhline(limits[name], color="red", ls="--", lw=1, label=f"min {limits[name]:g} lx")
    top = max(1.0, float(np.nanmax(lux.total[:, m, :])) if lux.total.size else 1.0, limits.get(name, 0.0))
    for span in report.states.cues:  # a line at each cue's GO, its number above it
        x = span.start / report.states.fps
        ax.axvline(x, color="#bbb", lw=0.5)
        ax.text(x, top * 1.04, span.cue, fontsize=6, color="#555", ha="left", va="bottom")
    ax.set_ylim(0, top * 1.15)
    ax.set_xlabel("show time (s)")
    ax.set_ylabel("lux")
    ax.set_title(f"mark {name}", pad=10)
    ax.legend(loc="center right", fontsize=7)
    return fig


def _tour_html(report: CheckReport) -> str:
    t = report.tour
    if t is None:
        return ""
    e = html.escape
    marks = "".join(f'<tr class="tour-mark" data-mark="{e(m)}"><td>{e(m)}</td><td>{v["home_min_lux"]:.0f}</td>'
                    f'<td>{v["away_min_lux"]:.0f}</td></tr>' for m, v in t["marks"].items())
    changes = "".join(
        f'<tr class="tour-{label}" data-kind="{e(p["kind"])}"><td>{label}</td><td>{e(p["kind"])}</td>'
        f'<td>{e(str(p["cue"] or "-"))}</td><td>{e(", ".join(x for x in (p["mark"], p["fixture"]) if x) or "-")}</td></tr>'
        for label, items in (("new", t["new"]), ("gone", t["gone"])) for p in items)
    return (f'<h2>Tour: {e(report.venue)} against {e(t["home_venue"])}</h2>'
            f'<table id="tour-marks"><thead><tr><th>mark</th><th>lowest lux where required, home</th>'
            f'<th>here</th></tr></thead><tbody>{marks or "<tr><td colspan=3>no required marks</td></tr>"}</tbody></table>'
            f'<table id="tour-changes"><thead><tr><th></th><th>kind</th><th>cue</th><th>where</th></tr></thead>'
            f'<tbody>{changes or "<tr><td colspan=4>the same problems in both venues</td></tr>"}</tbody></table>')


def write_html(report: CheckReport, venue, directory: str | Path) -> Path:
    """``directory/index.html``, self-contained; returns its path."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    e = html.escape
    s = report.summary()
    rows = []
    for i, p in enumerate(report.problems):
        thumb = _thumbnail(report, venue, p)
        img = f'<img alt="frame {p.frame}" src="{thumb}">' if thumb else ""
        rows.append(
            f'<tr class="problem {e(p.severity)}" id="p{i}" data-kind="{e(p.kind)}" data-cue="{e(str(p.cue))}">'
            f"<td>{e(p.severity)}</td><td>{e(p.kind)}</td><td>{e(str(p.cue or '-'))}</td>"
            f"<td>{p.start_s:.3f}-{p.end_s:.3f} s</td><td>{e(', '.join(x for x in (p.mark, p.fixture) if x) or '-')}</td>"
            f"<td>{e(p.message)}</td><td>{img}</td></tr>")
    plots = "".join(f'<figure><img alt="lux at {e(n)}" src="{u}"><figcaption>{e(n)}</figcaption></figure>'
                    for n, u in _lux_plots(report))
    sev = s["by_severity"]
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>showrender check: {e(report.show)}</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; }}
table {{ border-collapse: collapse; }} td, th {{ border-bottom: 1px solid #ddd; padding: 4px 8px; vertical-align: top; }}
tr.error td:first-child {{ color: #b00; font-weight: bold; }} tr.warning td:first-child {{ color: #a60; }}
img {{ max-width: 340px; }} figure img {{ max-width: 100%; }}
</style></head><body>
<h1>showrender check: {e(report.show)}</h1>
<p id="summary">Venue {e(report.venue)}; {s['frames']} frames at {s['fps']:g} fps ({s['duration_s']:.1f} s), {s['cues']} cues.
<b>{len(report.problems)}</b> problems: {sev['error']} errors, {sev['warning']} warnings, {sev['info']} notes.</p>
<h2>Problems</h2>
<table id="problems"><thead><tr><th>severity</th><th>kind</th><th>cue</th><th>time</th><th>where</th><th>problem</th><th>worst frame</th></tr></thead>
<tbody>{''.join(rows) or '<tr><td colspan="7">No problems.</td></tr>'}</tbody></table>
<h2>Lux at marks</h2>
{plots or '<p>No marks in the venue.</p>'}
{_tour_html(report)}<h2>Notes</h2><ul>{''.join(f'<li>{e(w)}</li>' for w in report.warnings) or '<li>none</li>'}</ul>
</body></html>
"""
    return write_text_atomic(d / "index.html", page)


def exit_code(report: CheckReport, fail_on: str = "error") -> int:
    """0 clean (nothing at or above ``fail_on``), 1 problems at or above it."""
    limit = severity_rank(fail_on)
    return 1 if any(severity_rank(p.severity) >= limit for p in report.problems) else 0
