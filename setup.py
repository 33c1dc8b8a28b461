"""ament_python build for exo_teleop (colcon on a ROS install, pip in the project venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'exo_teleop'

# One console script per node plus the `exo-teleop` command.
CONSOLE_SCRIPTS = [
    'exo-teleop = exo_teleop.tools.cli:main',
    'motor_driver = exo_teleop.nodes.motor_driver:main',
    'ft_sensor = exo_teleop.nodes.ft_sensor:main',
    'mock_hardware = exo_teleop.nodes.mock_hardware:main',
    'recorder = exo_teleop.nodes.recorder:main',
    'momentum_observer = exo_teleop.nodes.momentum_observer:main',
    'controller = exo_teleop.nodes.controller:main',
    'admittance = exo_teleop.nodes.admittance:main',
    'trajectory = exo_teleop.nodes.trajectory:main',
    'teleop_bridge = exo_teleop.nodes.teleop_bridge:main',
    'remote_sim = exo_teleop.nodes.remote_sim:main',
    'teleop_link = exo_teleop.nodes.teleop_link:main',
]

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    package_data={PACKAGE: ['interfaces.json']},  # tools/interfaces.py: the declared names
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml') + glob('config/*.urdf')),
        ('share/' + PACKAGE + '/config/zenoh', glob('config/zenoh/*.json5')),
    ],
    # Empty as in ROS packages: a ROS install satisfies the dependencies (package.xml);
    # the project venv installs the pinned wheels from requirements.txt.
    install_requires=[],
    zip_safe=True,
    maintainer='exo_teleop developers',
    maintainer_email='dev@exo-teleop.local',
    description='Haptic exoskeleton teleoperation: drivers, observer, controllers, mock hardware',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
