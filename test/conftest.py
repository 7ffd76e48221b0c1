"""Shared pytest fixtures: an isolated, localhost-only ROS domain per test."""
import os

import pytest

os.environ.setdefault('MPLBACKEND', 'Agg')
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


@pytest.fixture
def ros_domain():
    """Hold a fresh ROS_DOMAIN_ID (lock-file pool) for the test; yields the id."""
    from admt_ros.harness import ros_domain as _domain
    with _domain() as domain_id:
        yield domain_id
