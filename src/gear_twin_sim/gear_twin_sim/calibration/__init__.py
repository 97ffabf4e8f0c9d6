"""Model updating: the rig's named uncertain parameters and the frequency-domain surrogate.

Pure numpy/scipy (no rclpy, no bag reading): ``parameters`` maps the named parameters onto a
rig file's entries, ``surrogate`` predicts the TE features of a parameter set. The command
that fits them to measured bags lives in gear_twin_validation (it reads bags).
"""
