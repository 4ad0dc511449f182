"""Build script of the rlses_ros ament_python package (pip and colcon both use it)."""

from glob import glob
import os

from setuptools import find_packages
from setuptools import setup

package_name = 'rlses_ros'


def _share(subdir, pattern):
    """Return a data_files entry installing files matching pattern into share/<pkg>/subdir."""
    return (os.path.join('share', package_name, subdir), sorted(glob(pattern)))


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'benchmarks', 'benchmarks.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        _share('config', 'config/*.yaml'),
        _share('config/paper', 'config/paper/*.yaml'),
        _share('config/foxglove', 'config/foxglove/*.json'),
        _share('launch', 'launch/*.launch.xml'),
    ],
    # rclpy and the message packages come from ROS (apt on a ROS machine, the ros-jazzy-*
    # wheels in requirements.txt here), so they are deliberately not listed.
    install_requires=['numpy', 'pyyaml', 'mcap', 'mcap-ros2-support'],
    extras_require={'plot': ['matplotlib'], 'foxglove': ['foxglove-sdk'], 'ray': ['ray>=2.6']},
    python_requires='>=3.10',
    zip_safe=True,
    maintainer='rlses_ros maintainers',
    maintainer_email='rlses-maintainers@example.com',
    description='Extremum seeking with recursive least squares as ROS 2 nodes',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'es_controller = rlses_ros.nodes.controller:main',
            'rls_estimator = rlses_ros.nodes.estimator:rls_main',
            'demod_estimator = rlses_ros.nodes.estimator:demod_main',
            'static_map_plant = plant_sim_nodes.node:static_map_main',
            'dynamic_plant = plant_sim_nodes.node:dynamic_main',
            'abs_wheel_plant = plant_sim_nodes.node:abs_wheel_main',
            'mcap_recorder = rlses_ros.nodes.recorder:main',
            'mcap_player = rlses_ros.nodes.player:main',
            'y_from_topic = rlses_ros.nodes.y_from_topic:main',
            'theta_to_params = rlses_ros.nodes.theta_to_params:main',
            'rlses = rlses_ros.tools.cli:main',
        ],
        # Plug-ins: the built-in plants and maps are registered exactly as a user's package
        # would register its own (rlses_ros itself never imports plant_sim_nodes).
        'rlses_ros.plants': [
            'static_map_plant = plant_sim_nodes.maps:STATIC_MAP_PLANT',
            'dynamic_plant = plant_sim_nodes.dynamic:DYNAMIC_PLANT',
            'abs_wheel_plant = plant_sim_nodes.abs_wheel:ABS_WHEEL_PLANT',
        ],
        'rlses_ros.maps': [
            'paper_scalar = plant_sim_nodes.maps:paper_scalar',
            'paper_vector = plant_sim_nodes.maps:paper_vector',
            'quadratic = plant_sim_nodes.maps:quadratic',
        ],
        'rlses_ros.nodes': [
            'mcap_recorder = rlses_ros.nodes.tables:RECORDER',
            'mcap_player = rlses_ros.nodes.tables:PLAYER',
            'y_from_topic = rlses_ros.nodes.adapter_tables:Y_FROM_TOPIC',
            'theta_to_params = rlses_ros.nodes.adapter_tables:THETA_TO_PARAMS',
        ],
    },
)
