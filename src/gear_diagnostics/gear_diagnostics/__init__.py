"""Gear condition diagnostics from transmission error.

Spectra, mesh harmonics, sidebands, mean ESD (Eq. 7), condition metrics and fault location.
The core modules never import rclpy; ``plots`` (matplotlib) is imported only on request.
"""
