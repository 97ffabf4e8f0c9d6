"""ament_python package gear_twin_validation; also installs with `pip install -e`."""

from setuptools import find_packages, setup

PACKAGE = 'gear_twin_validation'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='gear_twin developers',
    maintainer_email='gear-twin@example.com',
    description=(
        'Validation of gear_twin against the paper: scenario sweeps, false-alarm rates, the '
        "paper's claims and the validation report."
    ),
    license='Apache-2.0',
    entry_points={
        # `gear-diagnostics sweep | paper | report`: gear_diagnostics' CLI loads the command
        # groups of this group, so the diagnosis core imports neither this package nor the
        # simulator it drives.
        'gear_diagnostics.commands': [
            'validation = gear_twin_validation.sweep_commands',
        ],
        # `gear-twin-sim calibrate` reads bags (gear_encoders, gear_diagnostics), which the
        # simulator may not import: it joins gear-twin-sim's CLI through this group.
        'gear_twin_sim.commands': [
            'calibrate = gear_twin_validation.calibrate_commands',
        ],
    },
)
