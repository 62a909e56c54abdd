"""``coop-teleop run --engine floor``: the ROS-free loop writes the run folder the graph writes.

One 1 s floor run of transport_base beside the session's 1 s graph run of it
(``transport_base_run``): the same summary figures to the last bit, the same CSVs byte for
byte, the same messages in the bag (but for what floor_recording says differs), the figures.
The wall times of both are printed, not asserted (they depend on the machine's load).
"""

import json

import pytest

from coop_teleop_bringup.bagio import open_bag
from coop_teleop_bringup.cli import main
from coop_teleop_bringup.runner import run
from coop_teleop_msgs import topics

# what a floor recording does not have (floor_recording): the nodes' safe-state transitions;
# and the energy packets are signed with each run's own fresh key (isolation.run_key_override)
NOT_RECORDED = {topics.DIAGNOSTICS}
OWN_KEY = {topics.channel_topic(side, 'energy') for side in (topics.MASTER_TX, topics.SLAVE_RX, topics.SLAVE_TX,
                                                              topics.MASTER_RX)}


@pytest.fixture(scope='module')
def floor_run(transport_base_run, tmp_path_factory):
    graph_out, graph = transport_base_run
    out = tmp_path_factory.mktemp('engine_floor')
    floor = run('transport_base', out, graph['scenario_overrides'], progress=False, engine='floor')
    print(f'\nwall time of 1 s of transport_base: graph {graph["wall_time_s"]:.2f} s, '
          f'floor {floor["wall_time_s"]:.2f} s (with its recording; cost per tick {floor["cost_per_tick_us"]})')
    return out, floor, graph_out, graph


def test_the_floor_summary_has_the_graphs_figures_bit_for_bit(floor_run):
    out, floor, _, graph = floor_run
    assert json.loads((out / 'summary.json').read_text())['engine'] == 'floor' and graph['engine'] == 'graph'
    assert floor['metrics'] == graph['metrics'] and floor['metrics']['object_velocity_error_rms']
    assert floor['passivity'] == graph['passivity']
    counts = {t: n for t, n in graph['messages_recorded'].items() if t not in NOT_RECORDED}
    assert {t: n for t, n in floor['messages_recorded'].items() if t not in NOT_RECORDED} == counts
    assert floor['messages_recorded'][topics.DIAGNOSTICS] == 0
    assert floor['rejections'] == {'floor': {}}


def test_the_floor_writes_the_graphs_csvs_byte_for_byte_and_the_figures(floor_run):
    out, floor, graph_out, _ = floor_run
    csvs = sorted(p.name for p in (graph_out / 'timeseries').glob('*.csv'))
    assert csvs and sorted(p.name for p in (out / 'timeseries').glob('*.csv')) == csvs
    for name in csvs:
        assert (out / 'timeseries' / name).read_bytes() == (graph_out / 'timeseries' / name).read_bytes(), name
    pngs = sorted(p.name for p in graph_out.glob('*.png'))
    assert pngs and sorted(p.name for p in out.glob('*.png')) == pngs
    assert all((out / name).stat().st_size > 0 for name in pngs)
    assert sorted(floor['snapshots']) == sorted(str(out / n) for n in pngs if n.startswith('snapshot_'))


def test_the_floor_bag_holds_the_graphs_messages_at_the_graphs_receive_times(floor_run):
    out, _, graph_out, _ = floor_run
    mine, theirs = open_bag(out / 'bag'), open_bag(graph_out / 'bag')
    assert set(mine.types) == set(theirs.types) - NOT_RECORDED
    for topic in mine.types:
        a, b = mine(topic), theirs(topic)
        assert [t for t, _ in a] == [t for t, _ in b], topic
        if topic in OWN_KEY:
            assert len(a) == len(b) and a != b, topic          # signed, each with its own key
        else:
            assert a == b, topic


def test_options_of_the_graph_alone_are_refused_with_the_floor_engine(capsys):
    assert main(['run', 'transport_base', '--engine', 'floor', '--processes']) == 2
    assert capsys.readouterr().err.strip() == \
        'coop-teleop: --processes: only for --engine graph (the floor engine has no nodes)'
    with pytest.raises(ValueError, match='domain_id: only for the node graph'):
        run('transport_base', engine='floor', domain_id=7)
