"""Time series from recorded messages: one row per stamp (a republished tick or a duplicated
packet is the same sample again), malformed sizes left out."""

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from coop_teleop_bringup import analysis


def _js(k, q, n=2):
    m = JointState(position=[q] * n, velocity=[0.0] * n, effort=[0.0] * n)
    m.header.stamp.nanosec = k * 1_000_000
    return (k, m)


def test_a_repeated_stamp_is_one_sample_and_the_first_copy_is_kept():
    rows = [_js(0, 0.0), _js(1, 1.0), _js(1, 9.0), _js(2, 2.0), _js(2, 2.0, n=3), _js(3, 3.0)]
    t, q, _, _ = analysis.joint_series(rows)
    assert t.tolist() == [0.0, 0.001, 0.002, 0.003]
    assert q[:, 0].tolist() == [0.0, 1.0, 2.0, 3.0]     # the repeat (9.0) and the malformed one dropped


def test_vector_series_drops_repeats_too():
    rows = []
    for k, fx in ((0, 1.0), (0, 1.0), (1, 2.0)):
        m = WrenchStamped()
        m.header.stamp.nanosec = k * 1_000_000
        m.wrench.force.x = fx
        rows.append((k, m))
    t, f = analysis.vector_series(rows, 'force')
    assert t.tolist() == [0.0, 0.001] and f[:, 0].tolist() == [1.0, 2.0]
