"""The ROS domain pool tests and harness runs draw from: $ADMT_ROS_DOMAIN_BASE / $ROS_DOMAIN_ID
and $ADMT_ROS_DOMAIN_POOL (admt_ros.harness.domain_pool, docs/guide/ros.md)."""
import os

import pytest

from admt_ros.core.params import ParameterError
from admt_ros.harness import domain_pool, ros_domain


def test_the_pool_follows_the_variables():
    assert domain_pool({}) == range(1, 101)
    assert domain_pool({'ROS_DOMAIN_ID': '40'}) == range(40, 102)          # capped at 101 (Linux ports)
    assert domain_pool({'ROS_DOMAIN_ID': '40', 'ADMT_ROS_DOMAIN_POOL': '10'}) == range(40, 50)
    assert domain_pool({'ROS_DOMAIN_ID': '40', 'ADMT_ROS_DOMAIN_BASE': '60'}) == range(60, 102)
    assert domain_pool({'ADMT_ROS_DOMAIN_BASE': '215'}) == range(215, 233)
    assert domain_pool({'ROS_DOMAIN_ID': '0', 'ADMT_ROS_DOMAIN_POOL': '1'}) == range(0, 1)


@pytest.mark.parametrize('env, name', [({'ROS_DOMAIN_ID': 'x'}, 'ROS_DOMAIN_ID'),
                                       ({'ADMT_ROS_DOMAIN_BASE': '300'}, 'ADMT_ROS_DOMAIN_BASE'),
                                       ({'ADMT_ROS_DOMAIN_POOL': '0'}, 'ADMT_ROS_DOMAIN_POOL')])
def test_a_bad_value_names_the_variable(env, name):
    with pytest.raises(ParameterError) as e:
        domain_pool(env)
    assert str(e.value).startswith(f'environment variable {name}: must be an integer') and '\n' not in str(e.value)


def test_ros_domain_draws_from_the_pool_and_a_nested_draw_keeps_the_users_base(monkeypatch):
    monkeypatch.setenv('ADMT_ROS_DOMAIN_BASE', '')
    monkeypatch.setenv('ROS_DOMAIN_ID', '90')
    monkeypatch.setenv('ADMT_ROS_DOMAIN_POOL', '12')
    with ros_domain() as a:
        assert 90 <= a < 102 and os.environ['ROS_DOMAIN_ID'] == str(a)
        assert domain_pool() == range(90, 102)                    # the user's 90, not the held id
        with ros_domain() as b:
            assert 90 <= b < 102 and b != a
    assert os.environ['ROS_DOMAIN_ID'] == '90'


def test_a_just_released_domain_rests_while_another_is_free(monkeypatch, tmp_path):
    """A killed node's participant stays discovered until its lease runs out (20 s): a domain
    released moments ago is taken only when no other is free, then the longest-resting one."""
    from admt_ros import harness
    monkeypatch.setattr(harness, 'LOCK_DIR', tmp_path)    # no state from earlier runs
    monkeypatch.setenv('ADMT_ROS_DOMAIN_BASE', '230')
    monkeypatch.setenv('ADMT_ROS_DOMAIN_POOL', '2')
    with ros_domain() as a:
        pass
    with ros_domain() as b:
        assert b != a                   # a rests
    with ros_domain() as c:
        assert c == a                   # both rest: the one released first
