"""Fault cases of the transport: what the stack guarantees when things go wrong.

``run_faults(out_dir, quick)`` runs five cases and returns one row per check,
``{fault, measured, bound, passed}`` (``coop-teleop faults`` prints them as a
table and writes ``faults.json``). One module per case, each module's text
says what it checks:

a. :mod:`.outage`: both directions of the link down for 2 s mid-transport, on
   the ROS-free loop (:func:`coop_teleop_bringup.floor.run_floor`, bit-for-bit
   equal to the graph).
b. :mod:`.bad_network`: bursty loss, duplication and reordering, on the
   ROS-free loop.
c. :mod:`.numerical`: NaN/inf and absurd input on sensors and commands,
   through the node graph.
d. :mod:`.tank_restart`: the slave tank dies and a new one joins, on the
   ROS-free loop.
e. :mod:`.intruder`: foreign publishers on guarded command topics, through
   the node graph.

:mod:`.common` holds what they share: the case table ``CASES``, the row
format, the recording floor run (:class:`~.common.FloorRecorder`, a
:class:`~coop_teleop_bringup.floor.FloorObserver`), :func:`run_faults` and
:func:`format_table`.
"""

from .bad_network import bad_network_case
from .common import CASES, FloorRecorder, _row, format_table, recorded_floor, run_faults
from .intruder import clock_intruder, intruder_case
from .numerical import numerical_case
from .outage import OUTAGE_SETTLE_S, RECOVERY_WINDOW_S, STARTUP_S, STEP_TOLERANCE, outage_case
from .tank_restart import TANK_DEATH_S, _object_series, tank_restart_case

__all__ = ['CASES', 'OUTAGE_SETTLE_S', 'RECOVERY_WINDOW_S', 'STARTUP_S', 'STEP_TOLERANCE', 'TANK_DEATH_S',
           'FloorRecorder', 'bad_network_case', 'clock_intruder', 'format_table', 'intruder_case',
           'numerical_case', 'outage_case', 'recorded_floor', 'run_faults', 'tank_restart_case',
           '_object_series', '_row']     # (the last two: the tests build rows and read object series)
