"""A tank with its two energy ports: the packets it sends and those it accepts.

The master node and the slave tank node each own one :class:`TankPort`, so
the energy tank (:mod:`.tank`) and the packet handling
(:mod:`coop_teleop_msgs.energy_codec`) are wired the same way on both sides.
ROS-free.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from coop_teleop_msgs.energy_codec import EnergyPacketError, EnergyReceiver, EnergySender

from coop_teleop_description.scenario_model import Scenario

from .tank import EnergyTank, TankConfig

MASTER_SENDER_ID = 1
SLAVE_SENDER_ID = 2


def tank_config(scenario: Scenario, side: str) -> TankConfig:
    """The TankConfig of ``side`` ('master' or 'slave') from the scenario's typed ``tanks`` section."""
    return TankConfig.from_section(scenario.tanks, side)


def hmac_key(scenario: Scenario) -> bytes | None:
    """The shared energy-packet key named by the scenario (never stored in it).

    ``security: {hmac_key_env: NAME}`` reads the key from that environment
    variable, ``security: {hmac_key_file: PATH}`` from a file. No key: CRC only.
    The section's third key, ``allowed_publishers``, is checked against the graph by
    :func:`coop_teleop_msgs.security.allowed_publishers` and enforced by the nodes'
    :class:`~coop_teleop_runtime.node_support.PublisherGuard`.
    """
    sec = scenario.security
    if sec.hmac_key_env:
        value = os.environ.get(sec.hmac_key_env)
        if not value:
            raise ValueError(f'security.hmac_key_env: environment variable {sec.hmac_key_env} is not set')
        return value.encode()
    if sec.hmac_key_file:
        data = Path(sec.hmac_key_file).expanduser().read_bytes().strip()
        if not data:
            raise ValueError(f'security.hmac_key_file: {sec.hmac_key_file} is empty')
        return data
    return None


class TankPort:
    """One side's tank plus its energy sender and receiver.

    ``receive(data)`` accepts a packet (its energy waits for the next tick) or
    raises EnergyPacketError; ``tick(...)`` runs (2.12)/(2.13) with everything
    accepted since the last tick and returns the packet to send, or None.

    Every packet sent acknowledges what was accepted from the peer, and the
    acknowledgements coming back book the energy lost in the channel back into
    this tank (see :mod:`coop_teleop_msgs.energy_codec`), so that loss in the
    channel does not drain both tanks through the SETP. On exchange samples a
    0 J packet carries the acknowledgement when there is news to acknowledge and
    no energy to send.
    """

    def __init__(self, config: TankConfig, sender_id: int, peer_id: int, key: bytes | None = None,
                 max_packet_J: float = 100.0) -> None:
        self.tank = EnergyTank(config)
        # Sequence numbers start at the wall-clock time in ns, so a restarted
        # node resumes above every number it used before and its packets are
        # not taken for replays by the peer, which keeps running.
        self.sender = EnergySender(sender_id, key, first_seq=time.time_ns())
        self.receiver = EnergyReceiver(key=key, max_energy_j=max_packet_J, allowed_senders={peer_id})
        self.peer_id = peer_id
        self._pending_J = 0.0
        self._pending_reclaim_J = 0.0
        self._acked_count = 0               # receiver.accepted_count at the last acknowledgement sent
        self._heard = False                 # a packet was accepted since the last tick
        self._last_heard_ns = None          # sim time of the tick that last had news from the peer

    @classmethod
    def for_side(cls, sc: Scenario, side: str) -> 'TankPort':
        me, peer = ((MASTER_SENDER_ID, SLAVE_SENDER_ID) if side == 'master'
                    else (SLAVE_SENDER_ID, MASTER_SENDER_ID))
        return cls(tank_config(sc, side), me, peer, hmac_key(sc), sc.tanks.max_packet_J)

    def start_empty(self) -> None:
        """Start with an empty tank: for a node that joins a loop already running (restarted).

        The scenario's ``initial_J`` is the energy of the system at t = 0; a node restarted
        later must not bring that energy in a second time, so it starts at 0 J and is filled
        by the peer through SETP. Only before the first tick."""
        t = self.tank
        if t.ledger.samples:
            raise RuntimeError('start_empty() after the first tick')
        t.level = 0.0
        t.ledger.initial = 0.0
        t.ledger.min_level = 0.0

    def receive(self, data) -> float:
        packet = self.receiver.accept(data)   # raises EnergyPacketError, counted by the receiver
        if self.tank.config.enabled:
            self._pending_J += packet.energy_j
            if packet.ack is not None:
                self._pending_reclaim_J += self.sender.process_ack(packet.ack)
        self._heard = True
        return packet.energy_j

    def peer_alive(self, stamp_ns: int) -> bool:
        """False once nothing was heard from the peer tank for peer_timeout_s (SETP then pauses)."""
        if self._heard or self._last_heard_ns is None:
            self._last_heard_ns = stamp_ns
            self._heard = False
        timeout = self.tank.config.peer_timeout_s
        return timeout <= 0.0 or (stamp_ns - self._last_heard_ns) <= timeout * 1e9

    def tick(self, stamp_ns: int, metered_J: float, harvested_J: float = 0.0) -> bytes | None:
        received, self._pending_J = self._pending_J, 0.0
        reclaimed, self._pending_reclaim_J = self._pending_reclaim_J, 0.0
        alive = self.peer_alive(stamp_ns)
        sent = self.tank.exchange(received, metered_J, harvested_J, peer_alive=alive, reclaimed_J=reclaimed)
        cfg = self.tank.config
        exchange_sample = cfg.enabled and (self.tank.ledger.samples - 1) % cfg.exchange_every == 0
        news = self.receiver.accepted_count > self._acked_count
        # energy to send; or a 0 J packet: an acknowledgement with news, or a heartbeat while
        # the peer is silent (so that both sides resume when the link returns)
        if sent > 0.0 or (exchange_sample and (news or not alive)):
            self._acked_count = self.receiver.accepted_count
            return self.sender.pack(sent, stamp_ns, self.receiver.ack(self.peer_id))
        return None

    def telemetry(self, stamp_ns: int) -> list[float]:
        """Values in the order of coop_teleop_msgs.topics.TANK_FIELDS."""
        t, led = self.tank, self.tank.ledger
        return [stamp_ns * 1e-9, t.level, led.initial, led.harvested, led.received, led.sent,
                led.metered, t.last_scale, float(t.last_saturated), led.reclaimed]


__all__ = ['TankPort', 'tank_config', 'hmac_key', 'EnergyPacketError',
           'MASTER_SENDER_ID', 'SLAVE_SENDER_ID']
