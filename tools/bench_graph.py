#!/usr/bin/env python3
"""What the ROS 2 node graph costs over the plain-Python floor loop, per tick and per node.

A benchmark, not a test: it prints figures, all measured in one invocation, for one
scenario run for ``--duration`` seconds of simulated time (lockstep, so every run
computes the same ticks):

1. real-time factor (sim time / wall time) of
     * the floor (``floor.run_floor``: the same cores in one Python loop, no ROS),
     * the in-process graph (``runner.run``: every node in one rclpy context, one executor),
     * the multi-process graph (``runner.run(processes=True)``: one process per node),
   and the ratios graph wall time / floor wall time for both graph modes.
2. for the in-process graph, the per-tick cost of every node, measured by wrapping --
   for the duration of that run only -- with ``time.perf_counter`` accumulators
     * the ROS-free core methods each node calls (MasterSide.tick/advance,
       SlaveTankSide.serve, the arm controller's step, the world's
       sensors/step/object_state, the relay's Link.poll/send), and
     * every Python callback each node registers (``Node.create_subscription`` /
       ``create_timer`` are wrapped while the graph is built), i.e. the core plus
       the node's message conversion and its ``publish`` calls;
   next to the same cores' cost in an instrumented floor run, the floor's own
   per-part accounting (``cost_per_tick_us``), and the remainder of the graph's
   wall time per tick ("executor + messaging").

3. the headline figures (``"rtf"`` in ``--json``): the real-time factor of every mode from
   runs without any instrumentation (the timed run of 2. carries the wrappers' cost), the
   in-process graph's callbacks and messages per tick, the load average and the CPU
   calibration (tools/calibration.py) before and after; with ``--baseline DIR|REV`` the same
   real-time factors of another checkout of the code (a directory, or a git revision checked
   out for the run in a temporary ``git worktree``), measured in a subprocess with that
   checkout's packages first on the Python path (its node processes too), and the speedup
   (this code's RTF over the baseline's, per mode).
4. a bare rclpy ring of the in-process graph's shape (``"bare_ring"`` in ``--json``;
   tools/bare_ring.py): as many messages per tick, in sequence, and as many callbacks per tick,
   with no computation, measured in the same invocation: what rclpy and Fast DDS alone cost for
   that shape here, beside the graph's uninstrumented wall time per tick.

Wall times: floor = its loop; in-process graph = the plant's lockstep window
(first tick published -> last command applied); multi-process graph = the same
window, read from the plant process's log ("plant stats"), since the runner's own
wall time there includes process start-up, DDS discovery and the plant's start delay.

The machine is shared: the load average is printed next to the figures. Core
timings are wall-clock (perf_counter), so they include any preemption by other
processes that happened inside the timed call.

Usage:
    python tools/bench_graph.py [--scenario transport_base] [--duration 5]
                                [--skip-processes] [--json out.json] [--set key=value ...]
                                [--baseline DIR|REV]
Needs the node console scripts on PATH for the multi-process run.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the packages measured: this checkout's, or a baseline's (set by --baseline for its subprocess)
SRC_ENV = 'COOP_TELEOP_BENCH_SRC'
SRC = Path(os.environ.get(SRC_ENV) or ROOT / 'src')


def package_dirs(src: Path) -> list[str]:
    return [str(p) for p in sorted(src.glob('coop_teleop_*'))]


for _pkg in package_dirs(SRC):
    if _pkg in sys.path:
        sys.path.remove(_pkg)
    sys.path.insert(0, _pkg)
sys.path.insert(0, str(ROOT / 'tools'))
from bare_ring import bare_ring, ring_shape  # noqa: E402
from calibration import calibration_s  # noqa: E402

PC = time.perf_counter


def log(msg: str) -> None:
    sys.stderr.write(f'[bench_graph] {msg}\n')
    sys.stderr.flush()


def loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


# --------------------------------------------------------------------------- instrumentation
class Accumulators:
    """key -> [seconds, calls]."""

    def __init__(self) -> None:
        self.data: dict[tuple, list] = {}

    def slot(self, key: tuple) -> list:
        return self.data.setdefault(key, [0.0, 0])

    def total(self, pred=lambda key: True) -> tuple[float, int]:
        s = c = 0
        for key, (sec, n) in self.data.items():
            if pred(key):
                s += sec
                c += n
        return s, c


def _timed(fn, slot: list):
    def wrapper(*args, **kwargs):
        t0 = PC()
        try:
            return fn(*args, **kwargs)
        finally:
            slot[0] += PC() - t0
            slot[1] += 1
    return wrapper


def _timed_by_instance(fn, acc: Accumulators, owners: dict, part: str, name: str):
    """Like _timed, but the key carries the owner of ``self`` (which arm a controller belongs to)."""
    def wrapper(self, *args, **kwargs):
        t0 = PC()
        try:
            return fn(self, *args, **kwargs)
        finally:
            slot = acc.slot((owners.get(id(self), part), name))
            slot[0] += PC() - t0
            slot[1] += 1
    return wrapper


class Patches:
    """Monkeypatches applied in __enter__ and undone in __exit__."""

    def __init__(self) -> None:
        self._saved: list[tuple[object, str, object]] = []

    def set(self, owner, name: str, value) -> None:
        self._saved.append((owner, name, owner.__dict__[name] if isinstance(owner, type) else getattr(owner, name)))
        setattr(owner, name, value)

    def undo(self) -> None:
        for owner, name, value in reversed(self._saved):
            setattr(owner, name, value)
        self._saved.clear()


def core_methods():
    """(class, method, part) of every ROS-free core a node calls per tick; part = node it runs in."""
    from coop_teleop_channel.link import Link
    from coop_teleop_master.master_side import MasterSide
    from coop_teleop_sim.transport_world import TransportWorld
    from coop_teleop_sim.world import OneDofWorld
    from coop_teleop_slave.arm_control import OneDofArmController
    from coop_teleop_slave.slave_side import SlaveTankSide
    from coop_teleop_slave.transport_control import TransportArmController
    return [(Link, 'poll', 'relay'), (Link, 'send', 'relay'),
            (MasterSide, 'tick', 'master'), (MasterSide, 'advance', 'master'),
            (SlaveTankSide, 'serve', 'slave_tank'),
            (TransportArmController, 'request', 'arm'), (OneDofArmController, 'request', 'arm'),
            (TransportWorld, 'sensors', 'plant'), (TransportWorld, 'step', 'plant'),
            (TransportWorld, 'object_state', 'plant'),
            (OneDofWorld, 'sensors', 'plant'), (OneDofWorld, 'step', 'plant')]


def instrument_cores(patches: Patches, acc: Accumulators, arm_owners: dict, builder_sites) -> None:
    """Wrap the core methods; ``builder_sites`` are (module, 'build_arm_controller') bindings whose
    results are mapped to their arm, so each controller's step is booked to its own arm."""
    for cls, name, part in core_methods():
        fn = cls.__dict__[name]
        if part == 'arm':
            patches.set(cls, name, _timed_by_instance(fn, acc, arm_owners, 'arm ?', f'{cls.__name__}.{name}'))
        else:
            patches.set(cls, name, _timed(fn, acc.slot((part, f'{cls.__name__}.{name}'))))
    for module, attr in builder_sites:
        build = getattr(module, attr)

        def tracked(scenario, arm, _build=build):
            ctrl = _build(scenario, arm)
            arm_owners[id(ctrl)] = f'arm_controller_{arm}'
            return ctrl
        patches.set(module, attr, tracked)


def instrument_callbacks(patches: Patches, acc: Accumulators) -> None:
    """Wrap every subscription and timer callback a node registers while this is in force.

    Keys are (node name, topic) for subscriptions and (node name, 'timer') for timers."""
    from rclpy.node import Node
    create_sub, create_timer = Node.create_subscription, Node.create_timer

    def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
        slot = acc.slot((self.get_name(), topic))

        def cb(msg):                    # exactly one parameter: rclpy inspects the signature
            t0 = PC()
            try:
                callback(msg)
            finally:
                slot[0] += PC() - t0
                slot[1] += 1
        return create_sub(self, msg_type, topic, cb, *args, **kwargs)

    def create_timer_(self, period, callback, *args, **kwargs):
        slot = acc.slot((self.get_name(), 'timer'))

        def cb(*a):
            t0 = PC()
            try:
                return callback(*a)
            finally:
                slot[0] += PC() - t0
                slot[1] += 1
        return create_timer(self, period, cb, *args, **kwargs)

    patches.set(Node, 'create_subscription', create_subscription)
    patches.set(Node, 'create_timer', create_timer_)


def observe_executors(patches: Patches, seen: list) -> None:
    """Record which executor(s) get created (the runner imports EventsExecutor at call time)."""
    import rclpy.executors
    import rclpy.experimental.events_executor as ee
    factory = ee.EventsExecutor

    def events_executor(*args, **kwargs):
        ex = factory(*args, **kwargs)
        seen.append(f'rclpy.experimental.events_executor.EventsExecutor '
                    f'(C++ {type(ex).__module__}.{type(ex).__qualname__})')
        return ex
    patches.set(ee, 'EventsExecutor', events_executor)
    for cls in (rclpy.executors.SingleThreadedExecutor, rclpy.executors.MultiThreadedExecutor):
        init = cls.__dict__['__init__']

        def __init__(self, *args, _init=init, _name=cls.__name__, **kwargs):
            seen.append(f'rclpy.executors.{_name}')
            _init(self, *args, **kwargs)
        patches.set(cls, '__init__', __init__)


def wrapper_overhead_us(n: int = 200_000) -> float:
    """Extra cost of one call through a perf_counter wrapper (µs), best of 5."""
    def noop(x):
        return x
    wrapped = _timed(noop, [0.0, 0])
    best = float('inf')
    for _ in range(5):
        t0 = PC()
        for i in range(n):
            noop(i)
        t1 = PC()
        for i in range(n):
            wrapped(i)
        t2 = PC()
        best = min(best, ((t2 - t1) - (t1 - t0)) / n * 1e6)
    return max(best, 0.0)


# --------------------------------------------------------------------------- runs
def run_floor(scenario_name: str, overrides: list[str], instrumented: bool) -> dict:
    from coop_teleop_bringup import floor
    from coop_teleop_description.scenario import load_scenario
    scenario = load_scenario(scenario_name, overrides)
    acc, patches, owners = Accumulators(), Patches(), {}
    if instrumented:
        instrument_cores(patches, acc, owners, [(floor, 'build_arm_controller')])
    la0 = loadavg()
    try:
        out = floor.run_floor(scenario)
    finally:
        patches.undo()
    res = {'wall_time_s': out['wall_time_s'], 'ticks': out['ticks'],
           'real_time_factor': scenario.duration_s / out['wall_time_s'],
           'cost_per_tick_us': out['cost_per_tick_us'], 'loadavg_before': la0, 'loadavg_after': loadavg()}
    if instrumented:
        res['cores'] = acc.data
    return res


def run_graph_in_process(scenario_name: str, overrides: list[str], out_dir: Path) -> dict:
    from coop_teleop_bringup import runner
    from coop_teleop_slave import arm_controller_node
    cores, callbacks, owners, executors = Accumulators(), Accumulators(), {}, []
    patches = Patches()
    instrument_cores(patches, cores, owners, [(arm_controller_node, 'build_arm_controller')])
    instrument_callbacks(patches, callbacks)
    observe_executors(patches, executors)
    la0 = loadavg()
    try:
        summary = runner.run(scenario_name, out_dir, overrides, processes=False, progress=False,
                             plots=False, bag=False, snapshots=False)
    finally:
        patches.undo()
    plant = summary.get('plant') or {}
    return {'wall_time_s': summary['wall_time_s'], 'real_time_factor': summary['real_time_factor'],
            'ticks': plant.get('ticks'), 'missed_ticks': plant.get('missed_ticks'),
            'republished_ticks': plant.get('republished_ticks'), 'executor': executors,
            'cores': cores.data, 'callbacks': callbacks.data,
            'loadavg_before': la0, 'loadavg_after': loadavg()}


def run_graph_plain(scenario_name: str, overrides: list[str], out_dir: Path) -> dict:
    """The in-process graph as ``coop-teleop run`` runs it (no wrappers): its real-time factor
    and the messages per tick on the graph's topics (every one is recorded once)."""
    from coop_teleop_bringup import runner
    la0 = loadavg()
    summary = runner.run(scenario_name, out_dir, overrides, processes=False, progress=False,
                         plots=False, bag=False, snapshots=False)
    ticks = (summary.get('plant') or {}).get('ticks')
    messages = sum((summary.get('messages_recorded') or {}).values())
    return {'wall_time_s': summary['wall_time_s'], 'real_time_factor': summary['real_time_factor'],
            'ticks': ticks, 'messages_per_tick': messages / ticks if ticks else None,
            'loadavg_before': la0, 'loadavg_after': loadavg()}


def plant_stats_from_log(path: Path) -> dict | None:
    if not path.exists():
        return None
    m = None
    for m in re.finditer(r'plant stats: (\{.*\})', path.read_text(errors='replace')):
        pass
    if m is None:
        return None
    try:
        return ast.literal_eval(m.group(1))
    except (ValueError, SyntaxError):
        return None


def run_graph_processes(scenario_name: str, overrides: list[str], out_dir: Path) -> dict:
    from coop_teleop_bringup import runner
    from coop_teleop_runtime import node_support
    import inspect
    la0 = loadavg()
    t0 = time.monotonic()
    summary = runner.run(scenario_name, out_dir, overrides, processes=True, progress=False,
                         plots=False, bag=False, snapshots=False)
    total = time.monotonic() - t0
    stats = plant_stats_from_log(Path(summary['out_dir']) / 'logs' / 'plant.log')
    sim = summary['sim_time_s']
    res = {'end_to_end_wall_time_s': summary['wall_time_s'], 'call_time_s': total,
           'process_exit_codes': summary.get('process_exit_codes'),
           'executor': ('rclpy.experimental.events_executor.EventsExecutor in every node process '
                        '(per coop_teleop_runtime.node_support.run_node source)'
                        if 'EventsExecutor' in inspect.getsource(node_support.run_node)
                        else 'see coop_teleop_runtime.node_support.run_node'),
            'loadavg_before': la0, 'loadavg_after': loadavg()}
    if stats:
        res.update(wall_time_s=stats['wall_time_s'], ticks=stats['ticks'], missed_ticks=stats['missed_ticks'],
                   republished_ticks=stats['republished_ticks'], real_time_factor=sim / stats['wall_time_s'],
                   wall_source='plant log (lockstep window)')
    else:
        res.update(wall_time_s=summary['wall_time_s'], ticks=None, real_time_factor=summary['real_time_factor'],
                   wall_source='runner end-to-end (plant stats not found: includes start-up)')
    return res


# --------------------------------------------------------------------------- report
FLOOR_PART = {'relay': 'links', 'master': 'master', 'slave_tank': 'tank', 'plant': 'plant'}
NODE_ORDER = ['plant', 'relay', 'master', 'slave_tank']


def breakdown(graph: dict, floor_clean: dict, floor_cores: dict | None, arms: list[str],
              overhead_us: float) -> dict:
    ticks = graph['ticks']
    per = 1e6 / ticks

    def core_sum(data, node):
        return sum(v[0] for k, v in data.items() if k[0] == node) * per, \
            sum(v[1] for k, v in data.items() if k[0] == node) / ticks

    nodes = NODE_ORDER + [f'arm_controller_{a}' for a in arms]
    cb = graph['callbacks']
    rows = []
    for node in nodes:
        core_us, core_calls = core_sum(graph['cores'], node)
        cb_us = sum(v[0] for k, v in cb.items() if k[0] == node) * per
        cb_calls = sum(v[1] for k, v in cb.items() if k[0] == node) / ticks
        floor_core = None
        if floor_cores is not None:
            floor_core = sum(v[0] for k, v in floor_cores['cores'].items() if k[0] == node) \
                * 1e6 / floor_cores['ticks']
        rows.append({'node': node, 'core_us': core_us, 'core_calls_per_tick': core_calls,
                     'core_floor_us': floor_core,
                     'floor_part': FLOOR_PART.get(node),
                     'floor_part_us': floor_clean['cost_per_tick_us'].get(FLOOR_PART.get(node)),
                     'callbacks_us': cb_us, 'callbacks_per_tick': cb_calls})
    others = sorted({k[0] for k in cb} - set(nodes))
    extra = [{'node': n, 'callbacks_us': sum(v[0] for k, v in cb.items() if k[0] == n) * per,
              'callbacks_per_tick': sum(v[1] for k, v in cb.items() if k[0] == n) / ticks} for n in others]
    wall_us = graph['wall_time_s'] * per
    cores_us = sum(r['core_us'] for r in rows)
    cb_all_us = sum(v[0] for v in cb.values()) * per
    n_cb = sum(v[1] for v in cb.values()) / ticks
    n_core = sum(v[1] for v in graph['cores'].values()) / ticks
    arm_rows = [r for r in rows if r['node'].startswith('arm_controller_')]
    floor_wall_us = floor_clean['wall_time_s'] * 1e6 / floor_clean['ticks']
    return {
        'ticks': ticks, 'rows': rows, 'other_callbacks': extra,
        'arms_subtotal': {'core_us': sum(r['core_us'] for r in arm_rows),
                          'core_floor_us': (sum(r['core_floor_us'] for r in arm_rows)
                                            if floor_cores is not None else None),
                          'floor_part': 'controllers',
                          'floor_part_us': floor_clean['cost_per_tick_us'].get('controllers'),
                          'callbacks_us': sum(r['callbacks_us'] for r in arm_rows)},
        'graph_wall_per_tick_us': wall_us,
        'cores_per_tick_us': cores_us,
        'executor_and_messaging_per_tick_us': wall_us - cores_us,
        'node_code_outside_cores_per_tick_us': sum(r['callbacks_us'] - r['core_us'] for r in rows),
        'recorder_and_runner_callbacks_per_tick_us': sum(e['callbacks_us'] for e in extra),
        'outside_python_callbacks_per_tick_us': wall_us - cb_all_us,
        'callbacks_per_tick': n_cb,
        'outside_callbacks_per_dispatch_us': (wall_us - cb_all_us) / n_cb if n_cb else None,
        'floor_wall_per_tick_us': floor_wall_us,
        'floor_loop_outside_parts_per_tick_us': floor_wall_us - sum(floor_clean['cost_per_tick_us'].values()),
        'instrumentation': {'wrapper_overhead_us_per_call': overhead_us,
                            'wrapped_calls_per_tick': n_cb + n_core,
                            'estimated_overhead_per_tick_us': overhead_us * (n_cb + n_core)},
    }


def fmt(x, width=9, prec=1) -> str:
    if x is None:
        return '—'.rjust(width)
    return f'{x:{width}.{prec}f}'


def machine_line(meta: dict) -> str:
    """CPUs, Python and the load average at start and end of a benchmark (the machine is shared)."""
    return (f'machine: {meta["cpus"]} CPU(s), Python {meta["python"]}; load average (1/5/15 min) '
            f'at start {meta["loadavg_start"]}, at end {meta.get("loadavg_end")}')


def print_report(res: dict) -> None:
    p = print
    meta = res['meta']
    p(f'bench_graph: scenario {meta["scenario"]}, {meta["duration_s"]:g} s of sim time at dt = '
      f'{meta["dt_s"] * 1e3:g} ms, arms {meta["arms"]}')
    p(machine_line(meta))
    p(f'executor (in-process graph, observed): {", ".join(res["in_process"]["executor"]) or "none observed"}')
    if res.get('processes'):
        p(f'executor (multi-process graph): {res["processes"]["executor"]}')
    p('')
    p('1. Real-time factor (sim time / wall time of the lockstep run)')
    p(f'   {"run":<22}{"ticks":>7}{"wall s":>9}{"RTF":>8}{"µs/tick":>10}{"graph/floor":>13}   load avg during')
    fl = res['floor']
    rows = [('floor (plain loop)', fl, None), ('graph, in-process', res['in_process'], res['ratios'].get('in_process'))]
    if res.get('processes'):
        rows.append(('graph, multi-process', res['processes'], res['ratios'].get('processes')))
    for name, r, ratio in rows:
        us = r['wall_time_s'] * 1e6 / r['ticks'] if r.get('ticks') else None
        p(f'   {name:<22}{r.get("ticks") or "?":>7}{r["wall_time_s"]:>9.2f}{r["real_time_factor"]:>8.3f}'
          f'{fmt(us, 10)}{fmt(ratio, 13, 1) if ratio else "".rjust(13)}   '
          f'{r["loadavg_before"][0] if r["loadavg_before"] else "?"} -> '
          f'{r["loadavg_after"][0] if r["loadavg_after"] else "?"}')
    if res.get('processes'):
        pr = res['processes']
        p(f'   multi-process wall = {pr["wall_source"]}; the runner\'s end-to-end time, with process '
          f'start-up and discovery, was {pr["end_to_end_wall_time_s"]:.2f} s')
    for name, r in (('in-process', res['in_process']), ('multi-process', res.get('processes') or {})):
        if r.get('missed_ticks') or r.get('republished_ticks'):
            p(f'   NOTE {name}: {r.get("missed_ticks")} missed and {r.get("republished_ticks")} republished '
              f'ticks: the wall time includes plant timeouts')
    b = res['breakdown']
    p('')
    p(f'2. In-process graph, cost per tick by node (µs per tick, averaged over {b["ticks"]} ticks)')
    p('   core (graph)  = the node\'s ROS-free core methods, timed inside the graph run')
    p('   core (floor)  = the same methods, timed the same way in a second (instrumented) floor run')
    p('   floor part    = floor.run_floor\'s own accounting (uninstrumented floor run; boundaries in the notes)')
    p('   callbacks     = all Python callbacks of the node: core + message conversion + publish()')
    p(f'   {"node":<30}{"core(graph)":>12}{"core(floor)":>12}{"floor part":>12}{"":<13}'
      f'{"callbacks":>10}{"cb/tick":>8}')
    for r in b['rows']:
        part = f'({r["floor_part"]})' if r['floor_part'] else ''
        p(f'   {r["node"]:<30}{fmt(r["core_us"], 12)}{fmt(r["core_floor_us"], 12)}'
          f'{fmt(r["floor_part_us"], 12)} {part:<12}{fmt(r["callbacks_us"], 10)}{r["callbacks_per_tick"]:>8.1f}')
    a = b['arms_subtotal']
    p(f'   {"  arm controllers, all":<30}{fmt(a["core_us"], 12)}{fmt(a["core_floor_us"], 12)}'
      f'{fmt(a["floor_part_us"], 12)} {"(controllers)":<12}{fmt(a["callbacks_us"], 10)}')
    for e in b['other_callbacks']:
        p(f'   {e["node"] + " (not in floor)":<30}{"":>36}{"":<13}{fmt(e["callbacks_us"], 10)}'
          f'{e["callbacks_per_tick"]:>8.1f}')
    p('   ' + '-' * 95)
    p(f'   graph wall time per tick                                  {fmt(b["graph_wall_per_tick_us"])}')
    p(f'   - sum of the cores                                        {fmt(b["cores_per_tick_us"])}')
    p(f'   = executor + messaging                                    {fmt(b["executor_and_messaging_per_tick_us"])}')
    p(f'       node code outside the cores (msg conversion, publish) {fmt(b["node_code_outside_cores_per_tick_us"])}')
    p(f'       recorder + runner monitor callbacks                   '
      f'{fmt(b["recorder_and_runner_callbacks_per_tick_us"])}')
    p('       outside any Python callback (executor dispatch, take/')
    p(f'         deserialize, DDS delivery, idle waits)              {fmt(b["outside_python_callbacks_per_tick_us"])}'
      f'   = {b["outside_callbacks_per_dispatch_us"]:.1f} µs x {b["callbacks_per_tick"]:.1f} callbacks/tick')
    p(f'   floor wall time per tick                                  {fmt(b["floor_wall_per_tick_us"])}'
      f'   (loop outside its parts: {b["floor_loop_outside_parts_per_tick_us"]:.1f})')
    ins = b['instrumentation']
    p(f'   instrumentation: {ins["wrapped_calls_per_tick"]:.1f} wrapped calls/tick x '
      f'{ins["wrapper_overhead_us_per_call"]:.2f} µs = ~{ins["estimated_overhead_per_tick_us"]:.1f} µs/tick, '
      f'included in the graph figures above')
    p('')
    p('Notes: floor part boundaries differ from the cores: "links" = both link polls and the dispatch of what')
    p('they deliver (the link sends are inside "master" and "tank"); "master" = tick + advance + 4 link sends +')
    p('recording; "controllers" = world.sensors() + every arm\'s step + recording; "tank" = serve + 2 link sends')
    p('+ recording; "plant" = world.step only (the graph\'s plant core also counts sensors() and')
    p('object_state()). Callback and core times are wall-clock, so preemption by other load lands in them.')
    p('The graph also carries the recorder (one subscription per topic): its callbacks are listed, its share')
    p('of DDS delivery and dispatch is inside "outside any Python callback". Multi-process figures: RTF only.')


def rtf_runs(scenario_name: str, overrides: list[str], work: Path, processes: bool) -> dict:
    """Uninstrumented runs of every mode: {'floor': …, 'in_process': …, 'processes': …}."""
    log('floor (uninstrumented) ...')
    out = {'floor': run_floor(scenario_name, overrides, instrumented=False)}
    log('in-process graph (uninstrumented) ...')
    out['in_process'] = run_graph_plain(scenario_name, overrides, work / 'in_process_plain')
    if processes:
        log('multi-process graph ...')
        out['processes'] = run_graph_processes(scenario_name, overrides, work / 'processes')
    return out


def rtf_of(runs: dict) -> dict:
    return {mode: (r or {}).get('real_time_factor') for mode, r in runs.items()}


def speedup(rtf: dict, baseline_rtf: dict) -> dict:
    """Per mode: this code's real-time factor over the baseline's (None where one is missing)."""
    return {m: (v / baseline_rtf[m] if v and baseline_rtf.get(m) else None) for m, v in rtf.items()}


def baseline_checkout(spec: str, stack: contextlib.ExitStack) -> Path:
    """``spec``: a directory with the baseline's src/ (used as it is), or a git revision of this
    repository, checked out into a temporary worktree that is removed when ``stack`` closes."""
    path = Path(spec)
    if path.is_dir():
        if not (path / 'src').is_dir():
            raise SystemExit(f'--baseline {spec}: no src/ in that directory')
        return path.resolve()
    tmp = Path(tempfile.mkdtemp(prefix='bench_baseline-'))
    tree = tmp / 'tree'
    subprocess.run(['git', '-C', str(ROOT), 'worktree', 'add', '--detach', str(tree), spec], check=True,
                   stdout=subprocess.DEVNULL)

    def remove():
        subprocess.run(['git', '-C', str(ROOT), 'worktree', 'remove', '--force', str(tree)], check=False)
        shutil.rmtree(tmp, ignore_errors=True)
    stack.callback(remove)
    return tree


def baseline_runs(tree: Path, scenario: str, duration: float, overrides: list[str], processes: bool) -> dict:
    """:func:`rtf_runs` of the baseline checkout ``tree``, in a subprocess whose imports, and whose
    node processes' imports, find that checkout's packages first. The subprocess is the checkout's
    own copy of this script where it has one with ``--rtf-only`` (it speaks that checkout's API),
    else this script."""
    dirs = package_dirs(tree / 'src')
    env = dict(os.environ, **{SRC_ENV: str(tree / 'src')},
               PYTHONPATH=os.pathsep.join(dirs + [p for p in [os.environ.get('PYTHONPATH')] if p]))
    own = tree / 'tools' / 'bench_graph.py'
    script = own if own.is_file() and '--rtf-only' in own.read_text() else Path(__file__).resolve()
    cmd = [sys.executable, str(script), '--rtf-only', '--scenario', scenario,
           '--duration', repr(duration)] + [f'--set={o}' for o in overrides]
    if not processes:
        cmd.append('--skip-processes')
    log(f'baseline {tree} ...')
    out = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])   # the last line: the JSON


def print_rtf_table(res: dict) -> None:
    p = print
    rtf, base, up = res['rtf'], res.get('baseline_rtf') or {}, res.get('speedup') or {}
    p('')
    p('3. Real-time factor of uninstrumented runs' + (f' against the baseline {res["meta"]["baseline"]}'
                                                       if base else ''))
    p(f'   {"mode":<14}{"RTF":>8}{"baseline":>10}{"speedup":>9}')
    for mode, value in rtf.items():
        p(f'   {mode:<14}{fmt(value, 8, 3)}{fmt(base.get(mode), 10, 3)}{fmt(up.get(mode), 9, 2)}')
    p(f'   in-process graph: {res["callbacks_per_tick"]:.1f} Python callbacks and '
      f'{res["messages_per_tick"]:.1f} messages per tick')
    cal, load = res['calibration_s'], res['load']
    p(f'   calibration (tools/calibration.py) {cal["start"]:.2f} s at start, {cal["end"]:.2f} s at end; '
      f'load average {load["start"]} -> {load["end"]}')


def bare_ring_beside(res: dict) -> dict:
    """The bare rclpy ring (tools/bare_ring.py) of the in-process graph's messages and callbacks per
    tick, for as many ticks as the graph ran (at most 2000), and the graph's uninstrumented wall time
    per tick over the ring's."""
    messages, fanout = ring_shape(res['messages_per_tick'], res['callbacks_per_tick'])
    log(f'bare rclpy ring: {messages} messages x {fanout} callbacks per tick ...')
    ring = bare_ring(messages, fanout, min(res['in_process_plain']['ticks'] or 1000, 2000))
    graph = res['in_process_plain']
    ring['graph_wall_per_tick_us'] = graph['wall_time_s'] / graph['ticks'] * 1e6
    ring['graph_over_ring'] = ring['graph_wall_per_tick_us'] / ring['wall_per_tick_us']
    return ring


def print_bare_ring(res: dict) -> None:
    r = res['bare_ring']
    print('')
    print(f'4. A bare rclpy ring of the same shape (tools/bare_ring.py: {r["messages_per_tick"]} messages in sequence '
          f'per tick, {r["callbacks_per_tick"]} callbacks, no computation)')
    print(f'   ring {r["wall_per_tick_us"]:.0f} µs/tick wall ({r["cpu_per_tick_us"]:.0f} µs CPU, '
          f'{r["us_per_callback"]:.1f} µs per callback); the uninstrumented in-process graph '
          f'{r["graph_wall_per_tick_us"]:.0f} µs/tick = {r["graph_over_ring"]:.2f}x the ring')


def to_jsonable(obj):
    if isinstance(obj, dict):
        return {(':'.join(map(str, k)) if isinstance(k, tuple) else str(k)): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    return obj


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--scenario', default='transport_base', help='scenario name or YAML path (default: %(default)s)')
    ap.add_argument('--duration', type=float, default=5.0, help='seconds of sim time per run (default: %(default)s)')
    ap.add_argument('--set', dest='overrides', action='append', default=[], metavar='KEY=VALUE',
                    help='extra scenario override (repeatable)')
    ap.add_argument('--skip-processes', action='store_true', help='skip the multi-process graph run')
    ap.add_argument('--json', metavar='PATH', help='also write the figures as JSON')
    ap.add_argument('--keep-runs', metavar='DIR', help='keep the runner outputs (logs, CSVs) in DIR')
    ap.add_argument('--baseline', metavar='DIR|REV',
                    help='also measure the real-time factors of this checkout (a directory) or git revision')
    ap.add_argument('--rtf-only', action='store_true',
                    help='only the uninstrumented runs; print them as JSON on stdout (the baseline subprocess)')
    args = ap.parse_args(argv)
    if args.rtf_only:
        return _rtf_only(args)

    from coop_teleop_description.scenario import load_scenario
    from coop_teleop_slave.reflection import slave_arms
    overrides = list(args.overrides) + [f'duration_s={args.duration!r}']
    scenario = load_scenario(args.scenario, overrides)
    arms = [a for a, _ in slave_arms(scenario)]
    work = Path(args.keep_runs) if args.keep_runs else Path(tempfile.mkdtemp(prefix='bench_graph-'))
    work.mkdir(parents=True, exist_ok=True)
    res = {'meta': {'scenario': scenario.scenario, 'scenario_file': scenario.source,
                    'duration_s': scenario.duration_s, 'dt_s': scenario.dt_s, 'arms': arms,
                    'overrides': overrides, 'cpus': os.cpu_count(), 'python': platform.python_version(),
                    'loadavg_start': loadavg()}}
    cal0 = calibration_s()
    try:
        with contextlib.ExitStack() as stack:
            overhead = wrapper_overhead_us()
            plain = rtf_runs(args.scenario, overrides, work, processes=not args.skip_processes)
            res['floor'] = plain['floor']
            if plain.get('processes'):
                res['processes'] = plain['processes']
            res['in_process_plain'] = plain['in_process']
            log('floor (core methods timed) ...')
            floor_cores = run_floor(args.scenario, overrides, instrumented=True)
            res['floor_instrumented'] = floor_cores
            log('in-process graph (cores and callbacks timed) ...')
            res['in_process'] = run_graph_in_process(args.scenario, overrides, work / 'in_process')
            if args.baseline:
                res['meta']['baseline'] = args.baseline
                base = baseline_runs(baseline_checkout(args.baseline, stack), args.scenario, args.duration,
                                     args.overrides, processes=not args.skip_processes)
                res['baseline'] = base
                res['baseline_rtf'] = rtf_of(base)
        res['meta']['loadavg_end'] = loadavg()
        floor_wall = res['floor']['wall_time_s']
        res['ratios'] = {'in_process': res['in_process']['wall_time_s'] / floor_wall}
        if res.get('processes'):
            res['ratios']['processes'] = res['processes']['wall_time_s'] / floor_wall
        res['breakdown'] = breakdown(res['in_process'], res['floor'], floor_cores, arms, overhead)
        res['rtf'] = rtf_of(plain)
        if res.get('baseline_rtf'):
            res['speedup'] = speedup(res['rtf'], res['baseline_rtf'])
        res['callbacks_per_tick'] = res['breakdown']['callbacks_per_tick']
        res['messages_per_tick'] = plain['in_process']['messages_per_tick']
        res['bare_ring'] = bare_ring_beside(res)
        res['load'] = {'start': res['meta']['loadavg_start'], 'end': loadavg()}
        res['calibration_s'] = {'start': cal0, 'end': calibration_s()}
    finally:
        if not args.keep_runs:
            shutil.rmtree(work, ignore_errors=True)
    print_report(res)
    print_rtf_table(res)
    print_bare_ring(res)
    if args.json:
        Path(args.json).write_text(json.dumps(to_jsonable(res), indent=2, default=float) + '\n')
        log(f'wrote {args.json}')
    return 0


def _rtf_only(args) -> int:
    overrides = list(args.overrides) + [f'duration_s={args.duration!r}']
    work = Path(tempfile.mkdtemp(prefix='bench_graph-'))
    try:
        runs = rtf_runs(args.scenario, overrides, work, processes=not args.skip_processes)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(to_jsonable(runs), default=float))
    return 0


if __name__ == '__main__':
    sys.exit(main())
