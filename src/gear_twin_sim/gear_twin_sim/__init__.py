"""Digital twin of a geared drivetrain: 3D gear dynamics with pitting and simulated optical encoders."""
