"""Option types shared by the commands: numbers checked where they are parsed.

click's FloatRange lets NaN through (every comparison with NaN is false), so
a range here also refuses NaN and the infinities; the message is click's one
line (exit 2), naming the option.
"""

from __future__ import annotations

import math

import click


class FiniteRange(click.FloatRange):
    """A float range that refuses NaN and +-inf as well as values outside it."""

    def convert(self, value, param, ctx):
        rv = super().convert(value, param, ctx)
        if not math.isfinite(rv):
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return rv


# a draft size 1/k: 1, 0.5, 0.25... (the render checks the 1/k form; here 0, negatives, NaN go)
SCALE = FiniteRange(0.0, 1.0, min_open=True)
# ray-march steps inside each beam, as the show file's render.fog_steps allows
FOG_STEPS = click.IntRange(0, 256)
# the fraction of the width and height the fog is marched at (model.show.FOG_SCALES: 1, 0.5, 0.25)
FOG_SCALE = click.Choice(["1", "0.5", "0.25"])
# rates and times that divide or count frames: > 0 and finite
POSITIVE = FiniteRange(0.0, min_open=True)
NON_NEGATIVE = FiniteRange(0.0)
