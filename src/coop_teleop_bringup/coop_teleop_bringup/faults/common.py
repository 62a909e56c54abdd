"""What the fault cases share: the case table, the row format, a recording floor run, reading
a run's time series, and :func:`run_faults`, which runs the cases and writes ``faults.json``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from coop_teleop_description.scenario_model import Scenario

from .. import analysis
from ..floor import FloorObserver, run_floor

CASES = {
    # name: (scenario, full overrides, quick overrides)
    'outage': ('transport_outage', [], ['duration_s=6.5',
                                        'channel.master_to_slave.outages=[[3.0, 5.0]]',
                                        'channel.slave_to_master.outages=[[3.0, 5.0]]']),
    'bad_network': ('transport_bad_network', [], ['duration_s=3.0']),
    'numerical': ('transport_base', ['duration_s=4.0'], ['duration_s=1.0']),
    'tank_restart': ('transport_base', [], []),       # durations in tank_restart_case
    'intruder': ('transport_base', [], []),           # durations in intruder_case
}


# ---------------------------------------------------------------------- recording floor
class FloorRecorder(FloorObserver):
    """Records a floor run's plant ground truth at each sensor read, the arm controllers'
    diagnostics of every step they computed, and the rejections per node (as the graph's
    ``summary['rejections']``: ``master``, ``slave_tank``, ``arm_<arm>``)."""

    def __init__(self) -> None:
        self.truth: list[dict] = []
        self.diag: dict[str, list] = {}
        self.rejections: dict[str, dict[str, int]] = {'master': {}, 'slave_tank': {}}

    def after_sensors(self, t_ns, world, readings) -> None:
        g = world.ground_truth()
        names = list(g['released'])
        self.truth.append({'t': float(g['t']), 'p_o': g['object_position'], 'v_o': g['object_velocity'],
                           'f': np.array([np.linalg.norm(g['force_true'][a]) for a in names]),
                           'dn': np.array([g['normal_deformation'][a] for a in names]),
                           'released': any(g['released'].values()) or any(g['ever_released'].values())})

    def after_control(self, t_ns, arm, result) -> None:
        if result is not None and result[1] is not None:    # a held arm has no diagnostics
            self.diag.setdefault(arm, []).append(np.concatenate([[t_ns * 1e-9], result[1]]))

    def on_rejection(self, who, reason) -> None:
        counts = self.rejections.setdefault(who, {})
        counts[reason] = counts.get(reason, 0) + 1


def _layout(sc: Scenario, arm: str) -> list[tuple[str, int]]:
    """The blocks of ``arm``'s diagnostics rows (transport_control.diagnostics_layout)."""
    from coop_teleop_slave.transport_control import TransportArmController
    return TransportArmController.from_scenario(sc, arm).layout


def recorded_floor(scenario: Scenario) -> dict:
    """run_floor(scenario) with a :class:`FloorRecorder`: its arrays, plus ``truth`` (the
    plant's ground truth per tick), ``diag`` (each arm's diagnostics blocks) and
    ``rejections`` (per node). The recorder only reads: the numbers are those of run_floor
    (and so of the graph)."""
    rec = FloorRecorder()
    out = run_floor(scenario, observers=(rec,))
    rows = rec.truth
    out['truth'] = {'t': np.array([r['t'] for r in rows]), 'p_o': np.array([r['p_o'] for r in rows]),
                    'v_o': np.array([r['v_o'] for r in rows]), 'f': np.array([r['f'] for r in rows]),
                    'dn': np.array([r['dn'] for r in rows]),
                    'released': bool(any(r['released'] for r in rows))}
    out['diag'] = {a: analysis.diagnostics_blocks(np.array(rec.diag.get(a, [])), _layout(scenario, a))
                   for a in out['joints']}
    out['rejections'] = rec.rejections
    return out


# ---------------------------------------------------------------------- rows and series
def _row(fault: str, measured: str, bound: str, passed: bool, value=None) -> dict:
    return {'fault': fault, 'measured': measured, 'bound': bound, 'passed': bool(passed), 'value': value}


def _timeseries(run_dir: Path, name: str) -> np.ndarray:
    """A run's ``timeseries/<name>.csv`` (header skipped)."""
    return np.loadtxt(Path(run_dir) / 'timeseries' / f'{name}.csv', delimiter=',', skiprows=1, ndmin=2)


def _desired_peaks(run_dir: Path, sc: Scenario, arms: list[str]) -> tuple[float, float]:
    """(largest |pdot_o^d|, largest |f^d|) the arm controllers applied, from their diagnostics."""
    v_peak = f_peak = 0.0
    for a in arms:
        blocks = analysis.diagnostics_blocks(_timeseries(run_dir, f'arm_{a}_diagnostics'), _layout(sc, a))
        v_peak = max(v_peak, float(np.linalg.norm(blocks['pdot_o_d'], axis=1).max()))
        f_peak = max(f_peak, float(np.linalg.norm(blocks['f_d'], axis=1).max()))
    return v_peak, f_peak


def _max_step(x: np.ndarray, sel: np.ndarray) -> float:
    """Largest tick-to-tick step (norm) of x over the steps ending at the selected ticks."""
    steps = np.linalg.norm(np.diff(x, axis=0), axis=1)
    s = sel[1:]
    return float(steps[s].max()) if np.any(s) else 0.0


# ---------------------------------------------------------------------- all cases
def run_faults(out_dir, quick: bool = False, cases=tuple(CASES), progress: bool = False) -> list[dict]:
    """Run the fault cases; returns the table rows and writes ``out_dir/faults.json``."""
    from . import bad_network, intruder, numerical, outage, tank_restart   # (each imports this module)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = {'outage': lambda: outage.outage_case(quick),
           'bad_network': lambda: bad_network.bad_network_case(quick),
           'numerical': lambda: numerical.numerical_case(out, quick, progress=progress),
           'tank_restart': lambda: tank_restart.tank_restart_case(quick),
           'intruder': lambda: intruder.intruder_case(out, quick, progress=progress)}
    rows, details = [], {}
    for case in cases:
        if case not in run:
            raise ValueError(f'unknown fault case {case!r}; cases: {list(CASES)}')
        r, det = run[case]()
        for row in r:
            row['case'] = case
        rows += r
        details[case] = det
    (out / 'faults.json').write_text(json.dumps({'quick': quick, 'rows': rows, 'details': details},
                                                indent=2, default=_json_default) + '\n')
    return rows


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def format_table(rows: list[dict]) -> str:
    head = ('fault', 'what was measured', 'bound', 'pass/fail')
    body = [(r['fault'], r['measured'], r['bound'], 'PASS' if r['passed'] else 'FAIL') for r in rows]
    widths = [max(len(x[i]) for x in [head] + body) for i in range(4)]
    line = lambda cells: '| ' + ' | '.join(c.ljust(w) for c, w in zip(cells, widths)) + ' |'  # noqa: E731
    sep = '|' + '|'.join('-' * (w + 2) for w in widths) + '|'
    return '\n'.join([line(head), sep] + [line(b) for b in body])
