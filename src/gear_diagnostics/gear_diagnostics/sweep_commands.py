"""Sub-commands `sweep` and `paper` of gear-diagnostics (placeholder until issue 8 lands)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this group's sub-commands to `subparsers` (each sets `func(args) -> dict`)."""
