"""A run's rosbag2 folder: complete, readable by rosbags, and enough to redraw every figure.

One short transport run (1 s, the suite's shared ``transport_base_run``) and one short
1-DOF run (1 s, the suite's shared ``onedof_case4_run``) through the node graph; the bag is
read back with the rosbags library directly (not through our reader), then ``coop-teleop
plot BAG`` redraws the figures from it.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest

from coop_teleop_bringup.cli import main
from coop_teleop_msgs import topics

TRANSPORT_PNGS = ('transport_errors.png', 'transport_adaptation.png', 'transport_energy.png')
ARMS = ['right', 'left']
DT_NS = 1_000_000
TICKS = 1000                 # 1 s at 1 kHz (transport_base_run)
DELAY_TICKS = 50             # 50 ms each way in transport_base
ENERGY_EVERY = 10            # tanks exchange_every


@pytest.fixture(scope='module')
def transport_run(transport_base_run):
    out, summary = transport_base_run
    assert summary['sim_time_s'] * 1e9 == TICKS * DT_NS
    return out, summary


def read_bag(bag: Path):
    """{topic: (msgtype, [(t_ns, raw)])} with rosbags alone."""
    from rosbags.rosbag2 import Reader
    out = {}
    with Reader(bag) as reader:
        for conn in reader.connections:
            out.setdefault(conn.topic, (conn.msgtype, []))
        for conn, t, raw in reader.messages():
            out[conn.topic][1].append((t, bytes(raw)))
    return out


def expected_count(topic: str, republished: int) -> tuple[int, int]:
    """(low, high) message count of a topic over the run. A tick that waits for its commands longer
    than the plant's command_timeout_s (wall) is published again (``republished`` of them in this
    run, as many as the machine's load made): at most one more message per topic each. The safe
    states (/diagnostics) change four times in this 1 s run: each of the plant's two arms from
    waiting to running at the first tick, each controller from waiting to blending at the first
    master command (its 2 s resume ramp is still going at the end)."""
    if topic == topics.DIAGNOSTICS:
        return 4, 4
    n = TICKS // ENERGY_EVERY if topic.endswith('/energy') else TICKS
    delayed = topic.startswith((topics.SLAVE_RX, topics.MASTER_RX)) or topic.endswith('/diagnostics')
    slack = (DELAY_TICKS // (ENERGY_EVERY if topic.endswith('/energy') else 1) if delayed else 0) + 3
    return n - slack, n + 1 + republished


def test_bag_has_every_topic_and_deserializes_with_rosbags(transport_run):
    from rosbags.typesys import Stores, get_typestore
    out, summary = transport_run
    bag = out / 'bag'
    assert (bag / 'metadata.yaml').exists() and list(bag.glob('*.mcap'))
    data = read_bag(bag)
    graph = topics.graph_topics(ARMS)
    assert len(graph) == 32
    for topic, msg_type in graph:
        assert topic in data, f'{topic} missing from the bag'
        type_name, rows = data[topic]
        assert type_name == f'{msg_type.__module__.split(".")[0]}/msg/{msg_type.__name__}'
        low, high = expected_count(topic, summary['plant']['republished_ticks'])
        assert low <= len(rows) <= high, f'{topic}: {len(rows)} messages, expected {low}..{high}'
        stamps = [t for t, _ in rows]
        assert stamps == sorted(stamps) and 0 <= stamps[0] and stamps[-1] <= TICKS * DT_NS
    # the bag holds what the summary says was recorded
    assert {t: len(r) for t, (_, r) in data.items()} == {
        t: n for t, n in summary['messages_recorded'].items() if n}

    store = get_typestore(Stores.ROS2_JAZZY)

    def decoded(topic, i):
        type_name, rows = data[topic]
        t, raw = rows[i]
        return t, store.deserialize_cdr(raw, type_name)

    # WrenchStamped: the grasp force the master sends, and an arm's measured contact force
    t, m = decoded(topics.channel_topic(topics.MASTER_TX, 'grasp_force'), -1)
    stamp_ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
    assert 0 < stamp_ns <= t <= TICKS * DT_NS
    assert 0.5 < m.wrench.force.x <= 40.0                         # ramping towards 10 N, under the bound
    _, m = decoded(topics.arm_topic('right', 'wrench'), -1)
    f = np.array([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z])
    assert np.all(np.isfinite(f)) and 0.5 < np.linalg.norm(f) < 50.0
    # Float64MultiArray: tank telemetry and master state
    t, m = decoded(topics.tank_topic('master'), -1)
    row = np.asarray(m.data)
    assert row.shape == (len(topics.TANK_FIELDS),)
    fields = dict(zip(topics.TANK_FIELDS, row))
    assert fields['stamp_s'] == pytest.approx(t * 1e-9, abs=2e-3)
    assert fields['initial_J'] == pytest.approx(5.0) and 0.0 < fields['level_J'] < 20.0
    assert 0.0 <= fields['scale'] <= 1.0 and fields['saturated'] in (0.0, 1.0)
    _, m = decoded(topics.MASTER_STATE, -1)
    assert np.asarray(m.data).shape == (16,) and np.all(np.isfinite(m.data))
    _, m = decoded(topics.arm_topic('left', 'diagnostics'), -1)
    assert np.all(np.isfinite(m.data)) and len(m.data) > 10


def check_png(path: Path) -> None:
    import matplotlib.image as mpimg
    assert path.exists(), path
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert path.stat().st_size > 30_000, f'{path} is suspiciously small'
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 500 and img.shape[1] > 800
    assert float(np.std(img[..., :3])) > 0.05                      # not a blank canvas


def test_plot_cli_redraws_transport_figures_from_the_bag(transport_run, capsys):
    out, _ = transport_run
    for name in TRANSPORT_PNGS:                                     # the run drew them itself too
        check_png(out / name)
    replot = out / 'replot'
    assert main(['plot', str(out / 'bag'), '--out', str(replot)]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(Path(p).name for p in printed) == sorted(TRANSPORT_PNGS)
    for name in TRANSPORT_PNGS:
        check_png(replot / name)


def test_open_bag_matches_the_recorder_interface(transport_run):
    from geometry_msgs.msg import WrenchStamped
    from coop_teleop_bringup.bagio import open_bag
    out, _ = transport_run
    bag = open_bag(out / 'bag')
    assert {t for t, _, _ in bag.topics()} == {t for t, _ in topics.graph_topics(ARMS)}
    scenario = bag.scenario()
    assert scenario.kind == 'transport' and bag.arms_for(scenario) == ARMS
    rows = bag(topics.arm_topic('right', 'wrench'))
    assert isinstance(rows[0][1], WrenchStamped) and rows[0][0] <= rows[-1][0]
    assert bag('/not/a/topic') == []


@pytest.fixture(scope='module')
def onedof_run(tmp_path_factory, onedof_case4_run):
    """A copy of the suite's shared 1 s onedof_case4 run without the figure the run drew (the test
    removes its summary.json). A fixture, not inside the test: under capsys sys.stderr has no
    fileno, and the EventsExecutor calls faulthandler.enable() on it."""
    out = tmp_path_factory.mktemp('onedof') / 'run'
    shutil.copytree(onedof_case4_run[0], out)
    (out / 'onedof.png').unlink()
    return out


def test_plot_cli_onedof_and_bad_input(onedof_run, tmp_path, capsys):
    out = onedof_run
    assert main(['plot', str(out / 'bag')]) == 0                   # default: beside the bag
    printed = capsys.readouterr().out.split()
    assert [Path(p).name for p in printed] == ['onedof.png']
    check_png(out / 'onedof.png')
    # a folder that is not a bag, and a bag whose summary.json is gone: clear errors, exit code 2
    assert main(['plot', str(tmp_path)]) == 2
    assert 'not a rosbag2 folder' in capsys.readouterr().err
    (out / 'summary.json').unlink()
    assert main(['plot', str(out / 'bag')]) == 2
    assert 'scenario' in capsys.readouterr().err
    assert main(['plot', str(out / 'bag'), '--scenario', 'onedof_case4', '--out', str(tmp_path / 'p')]) == 0
    check_png(tmp_path / 'p' / 'onedof.png')
