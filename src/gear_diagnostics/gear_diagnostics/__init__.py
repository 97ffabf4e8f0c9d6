"""Gear condition diagnostics from transmission error: spectra, sidebands, mean ESD, metrics, fault location."""
