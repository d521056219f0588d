"""Build script of the aftdo_ros ament_python package."""
from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'aftdo_ros'

# Node executables: `ros2 run aftdo_ros <name>` on a full ROS 2 install.
NODES = [
    'sim_node',
    'fault_injector_node',
    'observer_node',
    'position_node',
    'attitude_node',
    'recorder_node',
]
#: the five graph nodes in one process (aftdo run --compose, compose:=true)
CONTAINER = 'graph_container'


def _tree(src):
    """Return data_files entries that mirror the folder ``src`` under share/."""
    entries = []
    for root, _dirs, files in os.walk(src):
        paths = [os.path.join(root, f) for f in files]
        if paths:
            entries.append((os.path.join('share', PACKAGE, root), paths))
    return entries


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ] + _tree('config'),
    install_requires=['setuptools'],
    # `aftdo campaign` runs on Dask distributed (scripts/setup.sh installs it).
    extras_require={'campaign': ['dask', 'distributed', 'pyarrow', 'bokeh']},
    zip_safe=False,
    maintainer='aftdo_ros developers',
    maintainer_email='aftdo-ros@users.noreply.invalid',
    description='Adaptive finite-time fault-tolerant quadrotor control on ROS 2 Jazzy.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': ['aftdo = aftdo_ros.cli:main'] + [
            f'{name} = {PACKAGE}.nodes.entry:{name}' for name in NODES + [CONTAINER]
        ],
    },
)
