"""A full disk for tests: every file this process writes stops at a size."""

from __future__ import annotations

import resource
import signal
from contextlib import contextmanager


@contextmanager
def files_at_most(nbytes: int):
    """Every file this process writes stops at ``nbytes`` (RLIMIT_FSIZE, SIGXFSZ ignored): the
    write that crosses it is cut short and the next fails (EFBIG instead of a full disk's
    ENOSPC), the same pattern of short writes as a disk that fills. Put back after the block."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    before = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, before)
