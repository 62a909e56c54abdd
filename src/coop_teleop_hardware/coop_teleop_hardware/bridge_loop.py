"""The bridge's fast loop and the connections of every arm (:class:`BridgeLoop`), ROS-free.

Every cycle (``hardware.rate_hz``, 500 Hz by default, on absolute deadlines) reads each arm,
writes its shaped reference and keeps timing statistics (achieved rate, period jitter p50/p99,
missed cycles). Connection handling: a lost service is reported once, the arm's last
reference is held by the robot's own loop (the bridge writes nothing), the bridge retries with
exponential back-off in a worker thread, and on reconnection the written reference starts from
the measured q, so nothing jumps. :meth:`BridgeLoop.shutdown` writes a hold reference (the
measured joint angles) to every connected arm before it disconnects.

:class:`BridgeLoop` runs in a thread of the calling process (:meth:`BridgeLoop.start`) or in
the calling thread (:meth:`BridgeLoop.run`, what the loop process of
:mod:`~coop_teleop_hardware.bridge_process` does).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .config import ArmLinkConfig, BridgeConfig
from .reference import ReferenceShaper
from .rr_clients import CLIENTS, ServiceLost, WrenchSensorClient


class Deadlines:
    """Absolute deadlines every ``period`` s and the timing figures of the cycles run on them.

    A late cycle does not shift the deadlines after it; deadlines already past when a cycle
    ends are counted as missed and skipped, not caught up.
    """

    def __init__(self, period: float, keep: int = 200_000) -> None:
        self.period = float(period)
        self._periods = deque(maxlen=keep)
        self.reset()
        self._next = None

    def reset(self) -> None:
        """Start the figures afresh (the schedule goes on)."""
        self._periods.clear()
        self.cycles = 0
        self.missed_cycles = 0
        self._t0 = self._t_last = None
        self._cpu0 = time.process_time()

    def begin(self) -> float:
        """The start of a cycle: its time (monotonic, s)."""
        now = time.monotonic()
        if self._next is None:
            self._next = now
        if self._t_last is not None:
            self._periods.append(now - self._t_last)
        else:
            self._t0 = now
        self._t_last = now
        self.cycles += 1
        return now

    def wait(self) -> None:
        """Sleep until the next deadline."""
        self._next += self.period
        delay = self._next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            late = int(-delay // self.period)
            if late:
                self.missed_cycles += late
                self._next += late * self.period

    def figures(self) -> dict:
        p = np.array(self._periods) if self._periods else np.zeros(1)
        jitter = np.abs(p - self.period)
        elapsed = (self._t_last - self._t0) if self._t0 is not None else 0.0
        return {'rate_hz_nominal': 1.0 / self.period,
                'rate_hz_achieved': (self.cycles - 1) / elapsed if elapsed > 0 else 0.0,
                'cycles': self.cycles, 'missed_cycles': self.missed_cycles,
                'period_ms_p50': float(np.percentile(p, 50) * 1e3), 'period_ms_p99': float(np.percentile(p, 99) * 1e3),
                'jitter_ms_p50': float(np.percentile(jitter, 50) * 1e3),
                'jitter_ms_p99': float(np.percentile(jitter, 99) * 1e3),
                # CPU time of the whole process per cycle: the loop's cost where it has a process to itself
                'process_cpu_ms_per_cycle': (time.process_time() - self._cpu0) / max(self.cycles, 1) * 1e3}


@dataclass
class ArmReading:
    q: np.ndarray
    dq: np.ndarray
    time: float                 # monotonic time of the reading
    connected: bool
    force: np.ndarray | None = None


@dataclass
class ArmLink:
    name: str
    n: int
    cfg: ArmLinkConfig
    shaper: ReferenceShaper
    client: object = None
    force_client: object = None
    connected: bool = False
    connecting: bool = False
    retry_at: float = 0.0
    backoff: float = 0.0
    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    q_time: float = 0.0
    force: np.ndarray | None = None
    disconnects: int = 0
    reconnects: int = 0
    attempts: int = 0
    last_error: str = ''
    outage_started: float | None = None
    outages: list = field(default_factory=list)     # durations [s]
    written: list = field(default_factory=list)     # (t, q_ref, q) of recent cycles (record_written > 0)
    last_ref: np.ndarray | None = None               # the last reference written
    q_before_outage: np.ndarray | None = None
    max_ref_step: float = 0.0                        # max |change| of the written reference between cycles [rad]
    resume_steps: list = field(default_factory=list)  # per reconnection: max |first reference - last one before|
    resume_q_jumps: list = field(default_factory=list)  # per reconnection: max |q now - q before the outage|
    restarted: bool = False
    failure_reported: bool = False                  # a failed connection attempt was logged in this outage
    writes_done: int = 0                             # completed writes of earlier connections
    overruns_done: int = 0


class BridgeLoop:
    """The fast loop and the connections of every arm. Thread-safe: :meth:`command` and
    :meth:`snapshot` may be called from other threads while the loop runs.

    ``log(level, text)`` receives the connection reports (once per outage, not per cycle);
    ``on_cycle(loop)``, if given, runs in the loop after every cycle (the loop process
    exchanges commands and readings there).
    """

    def __init__(self, cfg: BridgeConfig, arms: list[tuple[str, int]], log=None, record_written: int = 0,
                 on_cycle=None) -> None:
        import RobotRaconteur as RR
        from RobotRaconteurCompanion import RegisterStdRobDefServiceTypes
        self.cfg = cfg
        self.period = 1.0 / cfg.rate_hz
        self.log = log or (lambda level, text: None)
        self.on_cycle = on_cycle
        self._node = RR.RobotRaconteurNode()
        self._node.Init()
        self._setup = RR.ClientNodeSetup(node=self._node, argv=[])
        self._node._SetRequestTimeout(int(max(cfg.connect_timeout_s, 0.5) * 1000))   # ms
        try:                # TCP connect timeout (default 5 s; whole seconds): a retry must not hang longer
            self._setup.tcp_transport.DefaultConnectTimeout = max(1, int(round(cfg.connect_timeout_s)))
        except Exception:                                      # noqa: BLE001 - keep the default
            pass
        RegisterStdRobDefServiceTypes(self._node)
        self.links = {a: ArmLink(a, n, cfg.arms[a], ReferenceShaper(n, cfg.max_reference_speed,
                                                                    cfg.extrapolate_max_s))
                      for a, n in arms}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._record = int(record_written)
        self.deadlines = Deadlines(self.period)
        self.loop_errors = 0
        self.held_on_stop: dict[str, list | None] = {}      # arm -> the hold reference written at the stop

    # ------------------------------------------------------------------ public
    def start(self) -> None:
        """Run the loop in a thread of this process."""
        self._thread = threading.Thread(target=self.run, name='rr_bridge_loop', daemon=True)
        self._thread.start()

    def request_stop(self) -> None:
        self._stop.set()

    def reset_timing(self) -> None:
        """Start the timing figures afresh (a benchmark's steady-state window)."""
        self.deadlines.reset()

    def stop(self) -> None:
        """End the loop thread, hold every connected arm, disconnect."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.shutdown()

    def shutdown(self) -> None:
        """After the loop: write the measured joint angles as the hold reference of every connected
        arm (the robot stops where it is), then disconnect and shut the Robot Raconteur node down."""
        with self._lock:
            links = [(link, link.client, None if link.q is None else link.q.copy(), link.connected)
                     for link in self.links.values()]
        for link, client, q, connected in links:
            held = None
            if connected and client is not None and q is not None:
                try:
                    client.hold(q)
                    held = q.tolist()
                    self.log('info', f'{link.name}: hold reference written (the measured joint angles)')
                except Exception as exc:                       # noqa: BLE001 - the link may be gone
                    self.log('warn', f'{link.name}: could not write the hold reference ({exc})')
            self.held_on_stop[link.name] = held
            for c in (client, link.force_client):
                if c is not None:
                    c.close()
        try:
            self._node.Shutdown()
        except Exception:                                      # noqa: BLE001
            pass

    def command(self, arm: str, q_ref, t: float | None = None) -> None:
        """An approved position command for ``arm`` (ValueError if malformed: it is not used)."""
        link = self.links[arm]
        with self._lock:
            link.shaper.command(q_ref, time.monotonic() if t is None else t)

    def snapshot(self) -> dict:
        """ArmReading per arm (copies)."""
        out = {}
        with self._lock:
            for a, link in self.links.items():
                if link.q is None:
                    out[a] = ArmReading(np.zeros(link.n), np.zeros(link.n), 0.0, False)
                else:
                    out[a] = ArmReading(link.q.copy(), link.dq.copy(), link.q_time, link.connected,
                                        None if link.force is None else link.force.copy())
        return out

    @property
    def all_connected(self) -> bool:
        return all(link.connected for link in self.links.values())

    def stats(self) -> dict:
        out = {**self.deadlines.figures(), 'rate_hz_nominal': self.cfg.rate_hz, 'loop_errors': self.loop_errors,
               'held_on_stop': dict(self.held_on_stop), 'arms': {}}
        for a, link in self.links.items():
            c = link.client
            out['arms'][a] = {'connected': link.connected, 'connecting': link.connecting,
                              'disconnects': link.disconnects,
                              'reconnects': link.reconnects, 'connect_attempts': link.attempts,
                              'outages_s': [round(x, 3) for x in link.outages],
                              'writes': link.writes_done + getattr(c, 'writes', 0),
                              'write_overruns': link.overruns_done + getattr(c, 'write_overruns', 0),
                              'rejected_commands': link.shaper.rejected,
                              'max_reference_step_rad': link.max_ref_step,
                              'last_reference': None if link.last_ref is None else link.last_ref.tolist(),
                              'resume_step_rad': [float(x) for x in link.resume_steps],
                              'resume_q_jump_rad': [float(x) for x in link.resume_q_jumps],
                              'last_error': link.last_error}
        return out

    # ------------------------------------------------------------------ connections
    def _connect_worker(self, link: ArmLink) -> None:
        link.attempts += 1
        client = force_client = None
        try:
            client = CLIENTS[link.cfg.style](self._node, link.cfg.url, self.cfg.connect_timeout_s)
            q = np.asarray(client.q, dtype=float)
            if q.shape != (link.n,) or not np.all(np.isfinite(q)):
                raise ServiceLost(f'service reports {q.shape} joint angles, expected {link.n} finite values')
            if self.cfg.force_source == 'service':
                force_client = WrenchSensorClient(self._node, link.cfg.force_url, self.cfg.connect_timeout_s)
            client.write(q)                       # hold where the arm is: the first reference is the measured q
        except Exception as exc:                  # noqa: BLE001 - any failure: back off and retry
            for c in (client, force_client):
                if c is not None:
                    c.close()
            with self._lock:
                link.connecting = False
                link.backoff = min(max(link.backoff * self.cfg.retry_factor, self.cfg.retry_initial_s),
                                   self.cfg.retry_max_s)
                link.retry_at = time.monotonic() + link.backoff
                first = not link.failure_reported
                link.failure_reported = True
                link.last_error = str(exc)
            if first:
                self.log('warn', f'{link.name}: cannot connect to {link.cfg.url} ({exc}); retrying with back-off')
            return
        with self._lock:
            link.client, link.force_client = client, force_client
            link.force = None
            link.q = q.copy()
            link.dq = np.zeros(link.n) if client.dq is None else np.asarray(client.dq, dtype=float)
            link.q_time = time.monotonic()
            link.shaper.restart(q)
            if link.last_ref is not None:
                link.resume_steps.append(float(np.max(np.abs(q - link.last_ref))))
            if link.q_before_outage is not None:
                link.resume_q_jumps.append(float(np.max(np.abs(q - link.q_before_outage))))
            link.restarted = True
            link.connected, link.connecting = True, False
            link.backoff = 0.0
            if link.outage_started is not None:
                link.outages.append(time.monotonic() - link.outage_started)
                link.outage_started = None
                link.reconnects += 1
                self.log('info', f'{link.name}: reconnected to {link.cfg.url} after {link.outages[-1]:.2f} s; '
                                 'the reference restarts from the measured joint angles')
            else:
                self.log('info', f'{link.name}: connected to {link.cfg.url} ({link.cfg.style} style)')
            link.last_error = ''
            link.failure_reported = False

    def _lost(self, link: ArmLink, why: str) -> None:
        with self._lock:
            if not link.connected:
                return
            link.connected = False
            link.disconnects += 1
            link.q_before_outage = None if link.q is None else link.q.copy()
            link.outage_started = time.monotonic()
            link.last_error = why
            link.backoff = self.cfg.retry_initial_s
            link.retry_at = time.monotonic() + link.backoff
            clients = (link.client, link.force_client)
            link.writes_done += getattr(link.client, 'writes', 0)
            link.overruns_done += getattr(link.client, 'write_overruns', 0)
            link.client = link.force_client = None
        self.log('error', f'{link.name}: service {link.cfg.url} lost ({why}); holding the last reference '
                          f'(the robot keeps position), retrying every {self.cfg.retry_initial_s:g}..'
                          f'{self.cfg.retry_max_s:g} s')
        for c in clients:
            if c is not None:
                threading.Thread(target=c.close, daemon=True).start()

    # ------------------------------------------------------------------ the fast loop
    def _cycle(self, now: float) -> None:
        for link in self.links.values():
            if not link.connected:
                if not link.connecting and now >= link.retry_at:
                    link.connecting = True
                    threading.Thread(target=self._connect_worker, args=(link,), daemon=True).start()
                continue
            client = link.client
            try:
                client.poll()
                if link.force_client is not None:
                    link.force_client.poll()
                with self._lock:
                    q = np.asarray(client.q, dtype=float)
                    if client.q_time > link.q_time and q.shape == (link.n,) and np.all(np.isfinite(q)):
                        dt = client.q_time - link.q_time
                        if client.dq is not None:
                            link.dq = np.asarray(client.dq, dtype=float)
                        elif dt > 0:
                            a = 1.0 - math.exp(-2 * math.pi * self.cfg.velocity_filter_hz * dt)
                            link.dq = link.dq + a * ((q - link.q) / dt - link.dq)
                        link.q, link.q_time = q, client.q_time
                    if link.force_client is not None and link.force_client.force is not None:
                        link.force = link.cfg.force_sign * link.force_client.force
                    ref = link.shaper.next(now, self.period)
                if now - link.q_time > self.cfg.stale_timeout_s:
                    raise ServiceLost(f'no joint angles for {now - link.q_time:.2f} s')
                fc = link.force_client
                if fc is not None and link.force is not None and now - fc.time > self.cfg.stale_timeout_s:
                    raise ServiceLost(f'no force reading for {now - fc.time:.2f} s')
                if ref is not None:
                    if link.last_ref is not None and not link.restarted:
                        link.max_ref_step = max(link.max_ref_step, float(np.max(np.abs(ref - link.last_ref))))
                    link.restarted = False
                    link.last_ref = ref
                    client.write(ref)
                    if self._record:
                        link.written.append((now, ref, link.q.copy()))
                        if len(link.written) > self._record:
                            del link.written[:len(link.written) - self._record]
            except ServiceLost as exc:
                self._lost(link, str(exc))

    def run(self) -> None:
        """The loop, in the calling thread, until :meth:`request_stop` (on :class:`Deadlines`)."""
        while not self._stop.is_set():
            now = self.deadlines.begin()
            try:
                self._cycle(now)
            except Exception as exc:                           # noqa: BLE001 - never let the loop die
                self.loop_errors += 1
                try:
                    self.log('error', f'bridge loop error: {exc!r}')
                except Exception:                              # noqa: BLE001
                    pass
            if self.on_cycle is not None:
                self.on_cycle(self)
            self.deadlines.wait()
