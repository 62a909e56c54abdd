"""The lockstep is deterministic whatever the machine's load.

Each run goes with two CPU burners (stress-ng, or two Python busy loops), started and
stopped by the test. The graph must equal the ROS-free loop (floor.py) bit for bit, in
one process and as one process per node, over a clean link and over the bad network
(loss, duplication, reordering delay: every packet draws from the seeded link model in
the loop's order, so a message booked out of order changes the run), and no tick may
have gone on without what it waited for (``lockstep_*`` rejections).
"""

import numpy as np
import pytest

from cpu_burners import burning

from coop_teleop_bringup.floor import run_floor
from coop_teleop_bringup.runner import run
from coop_teleop_description.scenario import load_scenario

BURN_S = 900           # a bound only: the burners stop when the run is over
# 0.5 s: the comparison holds at every tick, and the bad network's 20 % bursty loss, duplicates
# and reordering delay act on hundreds of packets each way in that time
OVERRIDES = ['duration_s=0.5']
# the burners take both cores: no other xdist worker's test runs beside them
pytestmark = pytest.mark.exclusive


def csv(path):
    return np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)


def lockstep_rejections(out, summary):
    """Ticks that went on without what they waited for: counted in one process, logged in each."""
    if summary['rejections']:
        return {node: {r: n for r, n in reasons.items() if r.startswith('lockstep_')}
                for node, reasons in summary['rejections'].items()}
    return {log.name: [line for line in log.read_text().splitlines() if 'rejected input (lockstep_' in line]
            for log in (out / 'logs').glob('*')}


def assert_equals_the_loop(out, summary, scenario, overrides):
    plant = summary.get('plant') or {}
    # the plant's wall-clock safety (hold_timeout_s) brakes an arm whose command is late; a tick
    # held that way is not the loop's (the machine was loaded beyond that timeout)
    assert plant.get('missed_ticks', 0) == 0 and plant.get('held_ticks', 0) == 0, plant
    floor = run_floor(load_scenario(scenario, overrides))
    for side in ('master', 'slave'):
        np.testing.assert_array_equal(csv(out / f'timeseries/tank_{side}.csv'), floor[f'tank_{side}'], err_msg=side)
    for arm, joints in floor['joints'].items():
        np.testing.assert_array_equal(csv(out / f'timeseries/arm_{arm}_joints.csv'), joints, err_msg=arm)
    waits = lockstep_rejections(out, summary)
    assert not any(waits.values()), waits


@pytest.mark.parametrize('scenario', ['transport_base', 'transport_bad_network'])
def test_one_process_under_load_equals_the_ros_free_loop(scenario, tmp_path):
    with burning(BURN_S):
        summary = run(scenario, tmp_path, OVERRIDES, progress=False, plots=False, bag=False)
    assert_equals_the_loop(tmp_path, summary, scenario, OVERRIDES)


def test_separate_processes_under_load_equal_the_ros_free_loop(tmp_path):
    with burning(BURN_S):
        summary = run('onedof_case4', tmp_path, OVERRIDES, processes=True, progress=False, plots=False, bag=False)
    assert all(code == 0 for code in summary['process_exit_codes'].values()), summary['process_exit_codes']
    assert_equals_the_loop(tmp_path, summary, 'onedof_case4', OVERRIDES)
