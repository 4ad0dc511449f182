"""A user's plug-in package: one map for rlses_ros, registered through an entry point."""

from setuptools import setup

setup(
    name='rlses_test_maps',
    version='0.0.1',
    packages=['rlses_test_maps'],
    entry_points={'rlses_ros.maps': ['tilted_bowl = rlses_test_maps:tilted_bowl']},
)
