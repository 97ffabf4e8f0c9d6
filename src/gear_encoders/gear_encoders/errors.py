"""Error types of gear_encoders: every public function raises only these for bad input."""

from __future__ import annotations


class EncoderDataError(ValueError):
    """Edge data or configuration cannot be reconstructed (wrong encoder, counter width, layout)."""


class CalibrationError(EncoderDataError):
    """An encoder calibration cannot be learnt or applied (too short a run, wrong line count)."""
