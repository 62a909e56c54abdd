"""The launch files fail loudly, with ROS's own ``launch`` (skipped when it is not installed:
it is not on PyPI).

* a scenario that does not load stops the launch before any node starts, exit code 1;
* a node that exits before the run ends shuts the launch down with the reason, stops the
  other nodes and makes the launch exit 1 (graph.on_node_exit);
* the graph's source (the plant) exiting with 0 ends the launch with 0.

The node processes here are small Python processes standing in for the console scripts
(which ``ros2 launch`` finds only in a colcon install); the handlers are the launch files'.
"""

import sys
import time
from pathlib import Path

import pytest

pytest.importorskip('launch', reason="ROS's launch is not installed (not on PyPI)")
pytest.importorskip('launch_ros', reason="ROS's launch_ros is not installed (not on PyPI)")

from launch import LaunchDescription, LaunchService  # noqa: E402
from launch.actions import ExecuteProcess, IncludeLaunchDescription, RegisterEventHandler  # noqa: E402
from launch.event_handlers import OnProcessExit  # noqa: E402
from launch.launch_description_sources import PythonLaunchDescriptionSource  # noqa: E402

from coop_teleop_bringup.graph import on_node_exit  # noqa: E402

LAUNCH_DIR = Path(__file__).resolve().parents[2] / 'src' / 'coop_teleop_bringup' / 'launch'


def _run(ld: LaunchDescription) -> int:
    service = LaunchService()
    service.include_launch_description(ld)
    return service.run()


def _process(code: str) -> ExecuteProcess:
    return ExecuteProcess(cmd=[sys.executable, '-c', code], output='screen', sigterm_timeout='5')


@pytest.mark.parametrize('name', ['transport.launch.py', 'onedof.launch.py', 'transport_rr.launch.py'])
def test_a_scenario_that_does_not_load_fails_the_launch(name, capfd):
    ld = LaunchDescription([IncludeLaunchDescription(PythonLaunchDescriptionSource(str(LAUNCH_DIR / name)),
                                                     launch_arguments={'scenario': 'no_such_scenario'}.items())])
    assert _run(ld) == 1
    out, err = capfd.readouterr()
    assert "scenario 'no_such_scenario' not found" in out + err, out + err


def _graph(source_code: str, other_code: str) -> tuple[LaunchDescription, float]:
    source, other = _process(source_code), _process(other_code)
    return LaunchDescription([
        source, other,
        RegisterEventHandler(OnProcessExit(target_action=source, on_exit=on_node_exit('plant_node', True, 'ended'))),
        RegisterEventHandler(OnProcessExit(target_action=other, on_exit=on_node_exit('relay_node', False, 'ended'))),
    ]), time.monotonic()


LONG = 'import signal, sys, time; signal.signal(signal.SIGINT, lambda *a: sys.exit(0)); time.sleep(120)'


def test_a_node_that_dies_fails_the_launch_and_stops_the_others():
    ld, t0 = _graph(LONG, 'import sys; sys.exit(3)')
    assert _run(ld) == 1
    assert time.monotonic() - t0 < 60          # the plant was stopped, not waited for


def test_the_source_ending_the_run_ends_the_launch_with_0():
    ld, t0 = _graph('import time; time.sleep(1)', LONG)
    assert _run(ld) == 0
    assert time.monotonic() - t0 < 60
