"""Digital twin of a geared drivetrain: 3D gear dynamics, pits and simulated optical encoders."""
