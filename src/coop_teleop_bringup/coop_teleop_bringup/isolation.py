"""Runs that neither hear nor are heard by anything else on the host.

* A graph in one process (one rclpy context, so one DDS participant) is started with
  ``ROS_AUTOMATIC_DISCOVERY_RANGE=OFF``: the participant announces itself to nobody and
  discovers nobody, while its own publishers and subscriptions still match each other
  (:func:`discovery_off`).
* A graph of several processes needs discovery, so it gets a DDS domain of its own
  (:func:`claim_domain`): a per-domain lock file held for the whole run keeps two runs of
  this user apart, and a short look at the candidate domain's DDS graph skips domains
  where anything else (another user's run, a ``ros2 launch``) is already talking.
* The energy packets of a runner-started graph are HMAC-signed with a random key made
  for the run (:func:`run_key_override`), unless the scenario names a key of its own.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import secrets
import tempfile
import time
from pathlib import Path

from coop_teleop_description.scenario_model import Scenario

# ROS domain ids that are safe on every platform (ROS 2 "ROS_DOMAIN_ID" guidance): 1-101
# (0 is everybody's default).
DOMAIN_RANGE = range(1, 102)
# How long the look at a candidate domain listens for other participants, s (Fast DDS
# announces a new participant within a few tens of ms on an idle host; a heavily loaded one
# took more than 1 s at times). The lock files, not the look, keep this user's runs apart.
PROBE_S = 2.0
# The environment variable through which a runner-started graph's nodes read the run's key
# (security.hmac_key_env).
RUN_KEY_ENV = 'COOP_TELEOP_RUN_HMAC_KEY'


def discovery_off():
    """``ROS_AUTOMATIC_DISCOVERY_RANGE=OFF`` while the block runs (rcl reads it in ``rclpy.init``)."""
    return environment({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'})


def lock_dir() -> Path:
    """The folder of this user's per-domain lock files (the user's runtime dir, else tmp)."""
    base = os.environ.get('XDG_RUNTIME_DIR') or tempfile.gettempdir()
    path = Path(base) / f'coop_teleop-dds-{os.getuid()}'
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    return path


class DomainClaim:
    """A DDS domain held for one run: the lock file stays locked until :meth:`release`."""

    def __init__(self, domain_id: int, fd: int | None) -> None:
        self.domain_id, self._fd = domain_id, fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)          # closing the descriptor drops the flock
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def lock_file(name: str) -> int | None:
    """The descriptor of ``name`` in :func:`lock_dir`, locked (``flock``, exclusive) and holding
    this process's id, or None when another process holds it; closing it drops the lock."""
    fd = os.open(lock_dir() / name, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    os.ftruncate(fd, 0)
    os.write(fd, f'{os.getpid()}\n'.encode())
    return fd


def domain_is_quiet(domain_id: int, listen_s: float = PROBE_S) -> bool:
    """True when no other DDS participant is seen on ``domain_id`` within ``listen_s``
    (within the discovery range of the environment, as the run will use it)."""
    import rclpy
    from rclpy.context import Context
    from coop_teleop_runtime.node_support import shut_down
    context = Context()
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = None
    try:
        node = rclpy.create_node('coop_teleop_domain_probe', context=context)
        t_end = time.monotonic() + listen_s
        while time.monotonic() < t_end:
            # every ROS node publishes /rosout: a second publisher is someone else's (endpoint
            # discovery; node names come later, through the ROS graph topic)
            others = [n for n, _ in node.get_node_names_and_namespaces() if n != node.get_name()]
            if others or node.count_publishers('/rosout') > 1 or len(node.get_topic_names_and_types()) > 2:
                return False
            time.sleep(0.05)
        return True
    finally:
        shut_down(context, [node] if node is not None else [])


def claim_domain(domain_id: int | None = None, candidates=None, listen_s: float = PROBE_S) -> DomainClaim:
    """A domain for a multi-process run: ``domain_id`` as given (not probed: the caller
    chose it, e.g. to watch the run), else the first of ``candidates`` (default: the whole
    range, from a per-process start) that no other run of this user holds and where nothing
    else is seen talking within ``listen_s``."""
    if domain_id is not None:
        return DomainClaim(int(domain_id), None)
    if candidates is None:
        ids = list(DOMAIN_RANGE)
        first = os.getpid() % len(ids)
        candidates = ids[first:] + ids[:first]
    for d in candidates:
        fd = lock_file(f'domain-{d}.lock')
        if fd is None:
            continue
        if domain_is_quiet(d, listen_s):
            return DomainClaim(d, fd)
        os.close(fd)
    raise RuntimeError(f'no free DDS domain among {list(candidates)}: every one is locked or in use; '
                       'pass --domain-id')


def run_key_override(scenario: Scenario) -> tuple[list[str], dict[str, str]]:
    """(scenario overrides, environment) that make the run's energy packets HMAC-signed with a
    fresh random key, or nothing when the scenario names a key itself (``security.hmac_key_env``
    or ``hmac_key_file``, :func:`coop_teleop_channel.tank_port.hmac_key`)."""
    sec = scenario.security
    if sec.hmac_key_env or sec.hmac_key_file:
        return [], {}
    return [f'security.hmac_key_env={RUN_KEY_ENV}'], {RUN_KEY_ENV: secrets.token_hex(32)}



def run_key_scenario(scenario: Scenario) -> Scenario:
    """``scenario`` as the nodes load it with :func:`run_key_override`'s overrides: its
    ``security.hmac_key_env`` names the run's key variable. Set on the validated model, not
    validated again (the value is this module's constant, not input)."""
    security = scenario.security.model_copy(update={'hmac_key_env': RUN_KEY_ENV})
    return scenario.model_copy(update={'security': security})


@contextlib.contextmanager
def environment(values: dict[str, str]):
    """``values`` set in this process's environment while the block runs."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


__all__ = ['claim_domain', 'domain_is_quiet', 'discovery_off', 'environment', 'run_key_override', 'run_key_scenario',
           'DomainClaim', 'RUN_KEY_ENV']
