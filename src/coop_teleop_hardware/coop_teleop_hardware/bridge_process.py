"""The bridge's 500 Hz loop in a process of its own: :class:`RRBridge`.

Why a process: in the node's process the loop thread shares Python's GIL with the
executor and every callback of the node (and, in the one-process graphs, of the whole
graph); a thread waiting for the GIL misses its deadline, so the achieved rate fell with
the load of the rest of the process. In its own process the loop contends only for a CPU.

The exchange (newest value wins, nobody waits on anybody):

* commands, node -> loop: per arm one record ``[seq, t, q_ref...]`` in shared memory
  (``multiprocessing.RawArray``), checked in the node's process before they are written
  (a malformed command never reaches the loop); the loop reads every record each cycle
  and hands a new one to its :class:`~coop_teleop_hardware.reference.ReferenceShaper`;
* readings, loop -> node: per arm one record ``[seq, has_q, connected, q_time, has_force,
  q..., dq..., force...]`` written after every cycle;
* each record is a seqlock (one writer: the sequence number is odd while it is being
  written; a reader copies and retries while it was odd or changed), so neither side
  takes a lock the other could hold across a scheduling delay. This relies on stores and
  loads not being reordered among themselves, which holds on x86-64;
* a pipe for requests (statistics, stop) and one for the loop's log lines, relayed to the
  ``log`` callback by a thread of the node's process.

With ``priority`` > 0 the loop process runs under SCHED_FIFO at that priority (it needs
CAP_SYS_NICE or an rtprio limit; refused, it says so and runs at normal priority): on a
machine whose cores are busy with other work the loop then still gets its CPU on time.

Stopping: :meth:`RRBridge.stop` asks the loop to end; it writes the measured joint angles
as the hold reference of every connected arm, disconnects and sends its final statistics.
The loop process ignores SIGINT (a Ctrl-C reaches the whole process group; the node
decides when the bridge stops), ends the same way on SIGTERM, and when the node's process
is gone (its request pipe closes), so the arms are held however the node ends.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
import time

import numpy as np

from .bridge_loop import ArmReading, BridgeLoop
from .config import BridgeConfig
from .reference import ReferenceShaper

SAMPLE_HEAD = 4                # has_q, connected, q_time, has_force


def _sample_size(n: int) -> int:
    return SAMPLE_HEAD + 2 * n + 3


class SeqlockRecords:
    """Fixed-size float64 records in shared memory, each written by one process and read by another."""

    def __init__(self, raw, sizes: list[int]) -> None:
        self.buf = np.frombuffer(raw, dtype=np.float64)
        self.offsets = np.cumsum([0] + [s + 1 for s in sizes])[:-1].tolist()
        self.sizes = list(sizes)

    @staticmethod
    def allocate(ctx, sizes: list[int]):
        return ctx.RawArray('d', sum(s + 1 for s in sizes))

    def write(self, i: int, payload: np.ndarray) -> None:
        o = self.offsets[i]
        seq = self.buf[o]
        self.buf[o] = seq + 1.0                             # odd: being written
        self.buf[o + 1:o + 1 + self.sizes[i]] = payload
        self.buf[o] = seq + 2.0

    def read(self, i: int, tries: int = 1000) -> tuple[float, np.ndarray | None]:
        """(sequence number, payload copy); (0, None) if never written or never read consistently."""
        o = self.offsets[i]
        for _ in range(tries):
            s1 = self.buf[o]
            if s1 == 0.0:
                return 0.0, None
            if s1 % 2.0:
                continue
            data = self.buf[o + 1:o + 1 + self.sizes[i]].copy()
            if self.buf[o] == s1:
                return s1, data
        return 0.0, None

    def seq(self, i: int) -> float:
        return float(self.buf[self.offsets[i]])


def _pack_reading(r: ArmReading, n: int, has_q: bool) -> np.ndarray:
    out = np.zeros(_sample_size(n))
    out[:SAMPLE_HEAD] = (float(has_q), float(r.connected), r.time, float(r.force is not None))
    out[SAMPLE_HEAD:SAMPLE_HEAD + n] = r.q
    out[SAMPLE_HEAD + n:SAMPLE_HEAD + 2 * n] = r.dq
    if r.force is not None:
        out[SAMPLE_HEAD + 2 * n:] = r.force
    return out


def _unpack_reading(rec: np.ndarray | None, n: int, alive: bool) -> ArmReading:
    if rec is None or not rec[0]:
        return ArmReading(np.zeros(n), np.zeros(n), 0.0, False)
    force = rec[SAMPLE_HEAD + 2 * n:].copy() if rec[3] else None
    return ArmReading(rec[SAMPLE_HEAD:SAMPLE_HEAD + n].copy(), rec[SAMPLE_HEAD + n:SAMPLE_HEAD + 2 * n].copy(),
                      float(rec[2]), bool(rec[1]) and alive, force)


class _LoopSide:
    """The loop process's end of the exchange, run by the loop after every cycle."""

    def __init__(self, arms, commands: SeqlockRecords, samples: SeqlockRecords, ctl) -> None:
        self.arms = arms
        self.commands, self.samples, self.ctl = commands, samples, ctl
        self.seen = [0.0] * len(arms)

    def __call__(self, loop: BridgeLoop) -> None:
        for i, (arm, _) in enumerate(self.arms):
            if self.commands.seq(i) != self.seen[i]:
                seq, rec = self.commands.read(i)
                if rec is not None:
                    self.seen[i] = seq
                    try:
                        loop.command(arm, rec[1:], float(rec[0]))
                    except ValueError:                 # checked by the sender; counted by the shaper
                        pass
        snap = loop.snapshot()
        for i, (arm, n) in enumerate(self.arms):
            self.samples.write(i, _pack_reading(snap[arm], n, loop.links[arm].q is not None))
        try:
            if self.ctl.poll():
                request = self.ctl.recv()
                if request[0] == 'stats':
                    self.ctl.send((request[1], loop.stats()))
                elif request[0] == 'reset_timing':
                    loop.reset_timing()
                elif request[0] == 'stop':
                    loop.request_stop()
        except (EOFError, OSError):                # the node's process is gone: hold and end
            loop.request_stop()


def realtime_priority(priority: int) -> str:
    """Put the calling thread (and the threads it starts later) under SCHED_FIFO at ``priority``
    (1-99; 0 leaves the normal scheduler). Returns what happened, for the log."""
    if priority <= 0:
        return ''
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:       # no permission (CAP_SYS_NICE, rtprio limit) or not Linux
        return f'cannot run the loop at SCHED_FIFO priority {priority} ({exc}); it runs at normal priority'
    return f'the loop runs at SCHED_FIFO priority {priority}'


def _loop_process_main(cfg: BridgeConfig, arms, cmd_raw, smp_raw, ctl, events, priority: int = 0) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    send_lock = threading.Lock()

    def send(item) -> None:
        with send_lock:
            try:
                events.send(item)
            except (OSError, EOFError, ValueError):        # nobody listens any more
                pass

    note = realtime_priority(priority)     # before the Robot Raconteur node: its threads inherit it
    loop = BridgeLoop(cfg, arms, log=lambda level, text: send(('log', level, text)))
    if note:
        loop.log('warn' if note.startswith('cannot') else 'info', note)
    signal.signal(signal.SIGTERM, lambda *_: loop.request_stop())
    loop.on_cycle = _LoopSide(arms, SeqlockRecords(cmd_raw, [1 + n for _, n in arms]),
                              SeqlockRecords(smp_raw, [_sample_size(n) for _, n in arms]), ctl)
    send(('ready',))
    try:
        loop.run()
    finally:
        loop.shutdown()
        send(('final', loop.stats()))


class RRBridge:
    """The bridge with its loop in its own process; the interface of :class:`BridgeLoop`
    (start, stop, command, snapshot, all_connected, stats), callable from any thread."""

    def __init__(self, cfg: BridgeConfig, arms: list[tuple[str, int]], log=None,
                 start_timeout_s: float = 60.0, priority: int = 0) -> None:
        self.cfg = cfg
        self.arms = [(a, int(n)) for a, n in arms]
        self.index = {a: i for i, (a, _) in enumerate(self.arms)}
        self.log = log or (lambda level, text: None)
        self.start_timeout_s = float(start_timeout_s)
        ctx = mp.get_context('spawn')         # not fork: the node's process runs DDS and executor threads
        cmd_sizes = [1 + n for _, n in self.arms]
        smp_sizes = [_sample_size(n) for _, n in self.arms]
        cmd_raw, smp_raw = SeqlockRecords.allocate(ctx, cmd_sizes), SeqlockRecords.allocate(ctx, smp_sizes)
        self._commands = SeqlockRecords(cmd_raw, cmd_sizes)
        self._samples = SeqlockRecords(smp_raw, smp_sizes)
        self._ctl, child_ctl = ctx.Pipe()
        events, child_events = ctx.Pipe(duplex=False)
        self._events = events
        self._proc = ctx.Process(target=_loop_process_main, name='rr_bridge_loop', daemon=True,
                                 args=(cfg, self.arms, cmd_raw, smp_raw, child_ctl, child_events, int(priority)))
        self._child_ends = (child_ctl, child_events)
        self._ready = threading.Event()
        self._final: dict | None = None
        self._final_ready = threading.Event()
        self._ctl_lock = threading.Lock()
        self._cmd_lock = threading.Lock()
        self._rejected = {a: 0 for a, _ in self.arms}
        self._last_stats: dict | None = None
        self._request = 0
        self._reader: threading.Thread | None = None
        self._stopped = False

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the loop process; returns once it runs (RuntimeError if it does not within start_timeout_s)."""
        self._proc.start()
        for end in self._child_ends:
            end.close()
        self._reader = threading.Thread(target=self._read_events, name='rr_bridge_events', daemon=True)
        self._reader.start()
        if not self._ready.wait(self.start_timeout_s):
            self._terminate()
            raise RuntimeError(f'the bridge loop process did not start within {self.start_timeout_s:g} s')

    def _read_events(self) -> None:
        while True:
            try:
                item = self._events.recv()
            except (EOFError, OSError):
                break
            kind = item[0]
            if kind == 'log':
                try:
                    self.log(item[1], item[2])
                except Exception:                              # noqa: BLE001 - a logger shutting down
                    pass
            elif kind == 'ready':
                self._ready.set()
            elif kind == 'final':
                self._final = item[1]
                self._final_ready.set()
        self._final_ready.set()

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop the loop: it holds every connected arm, disconnects and exits (idempotent)."""
        if self._stopped or self._proc.pid is None:
            self._stopped = True
            return
        self._stopped = True
        try:
            with self._ctl_lock:
                self._ctl.send(('stop', 0))
        except (OSError, ValueError):
            pass
        self._final_ready.wait(timeout_s)
        self._proc.join(timeout=2.0)
        if self._proc.is_alive():
            self._terminate()
        if self._reader is not None:
            self._reader.join(timeout=1.0)
        self._ctl.close()

    def reset_timing(self) -> None:
        """Start the loop's timing figures afresh (a benchmark's steady-state window)."""
        with self._ctl_lock:
            self._ctl.send(('reset_timing', 0))

    def _terminate(self) -> None:
        self._proc.terminate()                 # SIGTERM: the loop still holds the arms
        self._proc.join(timeout=5.0)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout=1.0)

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    # ------------------------------------------------------------------ exchange
    def command(self, arm: str, q_ref, t: float | None = None) -> None:
        """An approved position command for ``arm`` (ValueError if malformed: it is not used)."""
        i, n = self.index[arm], self.arms[self.index[arm]][1]
        try:
            q = ReferenceShaper.checked(q_ref, n)
        except ValueError:
            self._rejected[arm] += 1
            raise
        rec = np.empty(1 + n)
        rec[0] = time.monotonic() if t is None else float(t)
        rec[1:] = q
        with self._cmd_lock:                   # one writer per record
            self._commands.write(i, rec)

    def snapshot(self) -> dict:
        """ArmReading per arm (copies); not connected once the loop process has ended."""
        alive = not self._stopped and self._proc.is_alive()
        return {a: _unpack_reading(self._samples.read(i)[1], n, alive) for i, (a, n) in enumerate(self.arms)}

    @property
    def all_connected(self) -> bool:
        return all(r.connected for r in self.snapshot().values())

    def stats(self, timeout_s: float = 5.0) -> dict:
        """The loop's statistics (BridgeLoop.stats) plus ``loop_process_pid``; the final ones after stop."""
        out = None
        if self._final is not None:
            out = self._final
        elif not self._stopped and self._proc.is_alive():
            with self._ctl_lock:
                self._request += 1
                try:
                    self._ctl.send(('stats', self._request))
                    end = time.monotonic() + timeout_s
                    while out is None and self._ctl.poll(max(end - time.monotonic(), 0.0)):
                        k, reply = self._ctl.recv()
                        if k == self._request:          # an older, timed-out request's reply is dropped
                            out = reply
                except (OSError, EOFError, ValueError):
                    out = None
        if out is None:
            out = self._last_stats
        if out is None:
            raise RuntimeError('the bridge loop process reported no statistics')
        self._last_stats = out
        out = {**out, 'arms': {a: dict(v) for a, v in out['arms'].items()}, 'loop_process_pid': self._proc.pid}
        for a, count in self._rejected.items():
            out['arms'][a]['rejected_commands'] += count
        return out
