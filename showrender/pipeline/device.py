"""Choosing the torch device, with one-line errors for a missing GPU."""

from __future__ import annotations

import torch

from showrender.errors import ShowrenderError


def resolve_device(device: str | torch.device | None, advice: str = 'device="cpu"') -> torch.device:
    """``"cpu"``, ``"cuda"``, ``"cuda:1"`` or ``"auto"`` (CUDA when present).

    ``advice`` is how the caller spells the CPU choice in the error for a
    missing GPU: the keyword argument from Python, ``--device cpu`` from the CLI.
    """
    if device is None or device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ShowrenderError(f"unknown device {device!r} (expected cpu, cuda, cuda:N or auto)") from None
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            why = "this torch build has no CUDA" if torch.version.cuda is None else "no CUDA device is visible"
            raise ShowrenderError(f"device {device!r} asked for, but {why}; use {advice}")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ShowrenderError(f"device {device!r} asked for, but only {torch.cuda.device_count()} CUDA device(s)")
    elif dev.type != "cpu":
        raise ShowrenderError(f"device {device!r} is not supported (expected cpu or cuda)")
    return dev
