"""A bad scenario stops `coop-teleop run` before any node starts: exit code 2 and one line
that names the key and the reason (runner.check_scenario), never a node's traceback."""

import re

import pytest

from coop_teleop_bringup import cli


@pytest.mark.parametrize('override, match', [
    ('tanks.bogus=1', r"tanks\.bogus: unknown key"),
    ('tanks.slave.beta=-0.1', 'beta'),
    ('controller.gains.K_d=-5', 'K_d'),
    ('controller.brake_stiffness=-1', r'controller\.brake_stiffness: input should be greater than or equal to 0'),
    ('channel.master_to_slave.loss=2', 'loss'),
    ('security.allowed_publishers./coop_teleop/clock=[relay]', 'not a topic of this graph'),
    ('security.allowed_publishers./coop_teleop/slave_rx/twist=[]', 'non-empty list of node names'),
    ('security.bogus=1', r"security\.bogus: unknown key"),
])
def test_a_bad_scenario_gives_one_clear_line_and_exit_code_2(override, match, tmp_path, capsys):
    code = cli.main(['run', 'transport_base', '--set', 'duration_s=0.01', '--set', override,
                     '--out', str(tmp_path / 'run'), '--no-progress', '--no-plots', '--no-bag', '--no-snapshots'])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.startswith('coop-teleop: ')]
    assert len(lines) == 1 and 'Traceback' not in err, err
    assert re.search(match, lines[0]), lines[0]
    assert not (tmp_path / 'run').exists()          # nothing started, nothing written
