"""Packaging for ros_cw_safety: pip-installable and colcon (ament_python) buildable."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'ros_cw_safety'

# One console script per node so `ros2 run ros_cw_safety <node>` works in a colcon workspace.
NODES = [
    'vlp16_driver',
    'extraction',
    'odometry',
    'tracker',
    'ble_scanner',
    'identity_fusion',
    'geofence',
    'display',
]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    package_data={package_name: ['web/*', 'scenarios/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
    ],
    python_requires='>=3.11',
    install_requires=['numpy', 'scipy', 'pyyaml'],
    zip_safe=True,
    maintainer='ros_cw_safety developers',
    maintainer_email='dev@ros-cw-safety.invalid',
    description='Excavator worker safety: VLP-16 LiDAR + BLE iBeacon fusion and geofencing.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'cw-safety = ros_cw_safety.cli:main',
        ]
        + [f'{node} = ros_cw_safety.nodes.{node}:main' for node in NODES],
    },
)
