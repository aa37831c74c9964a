"""The fuzzing harness in CI: a seeded few hundred mutated real files per registered reader,
each classified in a child process under an address-space limit and a timeout; the
committed regression inputs; the harness's own classification; memory on the worst inputs.

``SHOWRENDER_FUZZ_INPUTS`` (default 150 per reader) and ``SHOWRENDER_FUZZ_SEED``
(default 12) change the run; ``python scripts/fuzz.py`` runs thousands.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import harness

INPUTS = int(os.environ.get("SHOWRENDER_FUZZ_INPUTS", "150"))
SEED = int(os.environ.get("SHOWRENDER_FUZZ_SEED", "12"))


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(scope="module")
def targets(work) -> list[harness.Target]:
    if not harness.SHARED.is_dir():
        pytest.skip(f"shared sample data not found at {harness.SHARED}")
    return harness.discover(work)


def _run_all(targets, make) -> list[harness.Result]:
    with ThreadPoolExecutor(2) as pool:  # one child per reader, two at a time (2 cores)
        return [r for rs in pool.map(lambda t: harness.run_target(t, make(t)), targets) for r in rs]


def _report(failures: list[harness.Result]) -> str:
    return "\n".join(f"{r.target} {r.path.name}: {r.outcome}: {r.detail}" for r in failures)


def test_every_registered_reader_is_a_target_with_seeds(targets):
    from showrender.formats.registry import REGISTRIES

    registered = {f"{kind}:{f.name}" for kind, reg in REGISTRIES.items() for f in reg.formats
                  if f.read is not None and kind != "fuzz-selftest"}
    assert {t.id for t in targets} == registered
    assert all(t.seeds for t in targets), [t.id for t in targets if not t.seeds]


def test_the_harness_classifies_every_outcome(tmp_path):
    target = harness.Target("fuzz-selftest", "misbehave", ".txt")
    words = ["fine", "error", "bug", "hang", "memory", "crash", "fine"]
    inputs = []
    for i, word in enumerate(words):
        p = tmp_path / f"{i}.txt"
        p.write_text(word + " input")
        inputs.append((i, p))
    results = harness.run_target(target, inputs, timeout=5)
    assert [r.outcome for r in results] == ["read", "error", "traceback", "hang", "memory", "crash", "read"]


def test_fuzz_every_reader(targets, work):
    results = _run_all(targets, lambda t: harness.make_inputs(t, INPUTS, SEED, work / t.id.replace(":", "-")))
    counts = harness.summary(results)
    assert all(sum(c.values()) == INPUTS for c in counts.values()), counts
    failures = [r for r in results if r.outcome in harness.FAILURES]
    assert not failures, f"{len(failures)} of {len(results)} inputs failed (keep each with scripts/fuzz.py --save):\n" \
                         + _report(failures)


def test_the_committed_regression_inputs(targets, work):
    """Every failure the harness found once is kept in tests/fuzz/regressions/ and must stay fixed."""
    chosen = [t for t in targets if (harness.REGRESSIONS / t.id.replace(":", "-")).is_dir()]
    assert chosen, "no regression inputs committed"
    results = _run_all(chosen, lambda t: harness.regression_inputs(t, work / ("reg-" + t.id.replace(":", "-"))))
    failures = [r for r in results if r.outcome in harness.FAILURES]
    assert not failures, _report(failures)
