"""Transmission error reconstruction from two optical encoder edge streams (angular method)."""
