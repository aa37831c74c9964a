"""``showrender check``: validate a show without sitting through it."""

from __future__ import annotations

import sys
from pathlib import Path

import click


def venue_path(show: Path, venue: Path) -> Path:
    """``--venue`` as the docs write it: relative to the show file's folder (as the show's own
    ``venue:``), else to the current folder; a folder with no venue.json is a one-line error."""
    from showrender.errors import ShowrenderError

    tried = [venue] if venue.is_absolute() else [show.parent / venue, venue]
    for path in tried:
        if (path / "venue.json").is_file():
            return path.resolve()
    where = " nor ".join(str(p.resolve()) for p in dict.fromkeys(tried))
    raise ShowrenderError(f"--venue {venue}: no venue (a folder with venue.json) at {where}")


@click.command("check")
@click.argument("show", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--json", "json_path", type=click.Path(dir_okay=False, path_type=Path), help="Write the problems as JSON.")
@click.option("--html", "html_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Write a self-contained HTML report (index.html) into this folder.")
@click.option("--fail-on", type=click.Choice(["error", "warning", "info"]), default="error", show_default=True,
              help="Exit 1 when a problem of this severity or worse is found.")
@click.option("--venue", "other_venue", type=click.Path(file_okay=False, path_type=Path),
              help="Check the show in another venue (aim marks re-solved there) and list what changes; "
                   "a relative path is taken from the show file's folder, as its venue: is.")
@click.option("--no-images", is_flag=True, help="Skip the image checks (overexposure, flash).")
@click.option("--allow-outside", is_flag=True, help="Allow paths outside the show's folder tree.")
def cli(show, json_path, html_dir, fail_on, other_venue, no_images, allow_outside):
    """Check SHOW for unlit marks, overexposure, dark cues, flashes, live moves and DMX faults.

    \b
    Exit status: 0 clean, 1 problems at or above --fail-on, 2 the check could not run.
    Example:
      showrender check cues/demo.yaml --json report.json --html report/
    """
    from rich.console import Console

    from showrender.checks.report import exit_code, print_report, write_html, write_json
    from showrender.checks.run import run_checks
    from showrender.checks.show_input import load_for_check
    from showrender.checks.tour import compare

    console = Console(highlight=False)
    if other_venue is not None:
        other_venue = venue_path(show, other_venue)
    loaded, prep, states, timeline, config = load_for_check(show, other_venue, allow_outside)
    models = prep.rig.models
    report = run_checks(prep.venue, states, config, timeline=timeline, patch=loaded.patch, models=models,
                        images=not no_images, check_gaps=loaded.timeline is not None,
                        recorded=loaded.timeline is not None)
    if other_venue is not None:
        home = load_for_check(show, None, allow_outside)
        home_report = run_checks(home[1].venue, home[2], home[4], timeline=home[3], patch=home[0].patch,
                                 models=home[1].rig.models, images=not no_images,
                                 check_gaps=home[0].timeline is not None, recorded=home[0].timeline is not None)
        report.tour = compare(home_report, report)
    print_report(report, console)
    if json_path is not None:
        write_json(report, json_path)
        console.print(f"wrote {json_path}")
    if html_dir is not None:
        console.print(f"wrote {write_html(report, prep.venue, html_dir)}")
    sys.exit(exit_code(report, fail_on))
