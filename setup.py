"""Build script of the aftdo_ros ament_python package."""
from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'aftdo_ros'

# Node executables: `ros2 run aftdo_ros <name>` on a full ROS 2 install.
NODES = [
    'sim_node',
    'fault_injector_node',
    'estimator_node',
    'observer_node',
    'position_node',
    'attitude_node',
    'recorder_node',
]
#: the five graph nodes in one process (aftdo run --compose, compose:=true)
CONTAINER = 'graph_container'

# Runtime dependencies of a pip / venv install (`pip install .`); a system install
# gets the same through rosdep from package.xml. Versions are pinned by
# constraints.txt (scripts/setup.sh), not here.
INSTALL_REQUIRES = [
    'numpy',
    'scipy',
    'PyYAML',
    'numba',
    'tqdm',
    'matplotlib',
    'mcap',
    'mcap-ros2-support',
]

# Optional parts. `ros`: ROS 2 Jazzy's rclpy and message packages as pip wheels, for a
# venv without a ROS 2 install (a ROS 2 install provides them; a requirement here
# would not see them). `parquet`: `aftdo bag export --format parquet`. `campaign`:
# `aftdo campaign` on Dask distributed. `bench`: RotorPy, the peer of `aftdo bench sim`.
EXTRAS_REQUIRE = {
    'ros': ['ros-jazzy-rclpy[fastrtps]', 'ros-jazzy-common-interfaces'],
    'parquet': ['pyarrow'],
    'campaign': ['dask', 'distributed', 'pandas', 'pyarrow', 'bokeh'],
    'bench': ['rotorpy'],
}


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
    install_requires=INSTALL_REQUIRES,
    extras_require=EXTRAS_REQUIRE,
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
