"""ament_python build of snake_shape_ros (the repository root) and its sim_bridge package."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'snake_shape_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, f'{PACKAGE}.*', 'sim_bridge', 'sim_bridge.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,  # numba caches its compiled kernels beside the modules
    maintainer='snake_shape_ros developers',
    maintainer_email='snake-shape-ros@example.com',
    description='Shape control of a passive-wheeled snake robot that holds its head still.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            f'controller = {PACKAGE}.nodes.controller_node:main',
            f'change_shape = {PACKAGE}.apps.change_shape_client:main',
            f'dynamixel_driver = {PACKAGE}.nodes.dynamixel_driver_node:main',
            'sim_bridge = sim_bridge.bridge_node:main',
            f'simulate = {PACKAGE}.apps.simulate:main',
            f'benchmark = {PACKAGE}.apps.benchmark:main',
            f'demo = {PACKAGE}.apps.demo:main',
            f'precompile = {PACKAGE}.core.precompile:main',
            f'plots = {PACKAGE}.apps.plots:main',
            f'bag_recorder = {PACKAGE}.nodes.bag_recorder_node:main',
            f'robustness = {PACKAGE}.apps.robustness:main',
        ],
    },
)
