"""Energy tank of the passivity layer (thesis section 2.4, equations (2.10)-(2.18)).

One class serves both sides: the master tank (with the level controller of
(2.14)) and the shared slave tank of Remark 2. It is ROS-free; the master node
and the slave tank node call it once per sample.

Order of operations in sample ``k`` (the thesis's notation in brackets)::

    dE  = meter(tau*(k-1), q(k) - q(k-1))       # (2.10)/(2.11)   Delta E_j(k)
    h   = harvest(tau_LC(k-1), q(k) - q(k-1))   # energy the level controller took from the operator
    sent = exchange(received, dE, h)            # (2.12), (2.13)  E_j(k), E_j^-(k), E_j(k+1 bar)
    tau* = saturate(tau(k))                     # (2.15)-(2.17)   using E_j(k+1 bar)
    f_LC = level_controller(velocity)           # (2.14)          master only

Every joule is booked: ``level == initial + harvested + received + reclaimed - sent
- metered`` holds to rounding after every call (see :meth:`EnergyTank.balance_error`);
``reclaimed`` is energy this tank sent that the peer acknowledged as lost in the
channel (see :mod:`coop_teleop_msgs.energy_codec`), booked back.

Two implementation choices go beyond the thesis text and are documented here:

* The fundamental saturation (2.15) scales the command by k_s = E/E_d, which
  makes the drain rate proportional to the level, so the level decays towards
  zero instead of crossing it. In discrete time a single sample can still
  spend more than is left when the power is large; a one-sample budget guard
  scales the command further so that its predicted work stays below
  ``budget_fraction`` of the level. This keeps E >= 0 without changing the
  command when the tank is comfortably full. The prediction is
  ``tau* . Delta q`` with the displacement the plant's integrator (semi-implicit
  Euler) gives over one sample, ``Delta q = dt (qdot + dt (d + M^-1 tau*))``: with
  only the velocity (``d`` and ``M^-1`` unknown) it is ``tau* . qdot dt``, which
  misses the work of accelerating a light link from rest; the caller that knows
  a model passes an upper bound of the mobility ``M^-1`` and the drift ``d``
  (acceleration from everything but tau*), and the guard solves the quadratic
  in the scale factor.
* When the tank is disabled (the "no tanks" cases of 4.1.3) commands pass
  through unchanged and no energy is exchanged, but the work of the commands
  is still metered so the energy the controller creates can be reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from coop_teleop_description.checks import real
from coop_teleop_runtime.tunable import refuse_unknown


@dataclass
class TankConfig:
    """Parameters of one energy tank (Table 4.1 / Table 4.2 names in brackets).

    initial_J:   energy in the tank at start.
    desired_J:   desired level E_d [H_d]; also the knee of k_s in (2.15b).
    beta:        SETP fraction sent to the other tank each exchange [beta], Remark 1.
    alpha:       level-controller rate [alpha] of (2.14); 0 disables the level controller.
    limit:       command magnitude limit tau_lim of the second saturation (force or torque) [f_lm, f_ls].
    enabled:     False gives the tank-less cases: commands pass, energy is only metered.
    budget_fraction: at most this fraction of the level may be spent in one predicted sample.
    exchange_every: SETP sends every this many samples (1 = every sample). The fraction beta is
                 per exchange; with a delay of D samples about beta D / exchange_every of the
                 energy is in flight, so a slow exchange keeps more of it in the tanks.
    peer_timeout_s: SETP pauses while nothing has been heard from the other tank for this long
                 (0 = never pause). Sending into a dead link only loses energy (safe, but it
                 empties both tanks within seconds); holding it back is safe too and keeps it.
    mobility_margin: factor >= 1 on the caller's model of M^-1 in the budget guard (the slave
                 tank's nominal arm models, coop_teleop_slave.step_model), for model error.
    """

    initial_J: float = 0.0
    desired_J: float = 1.0
    beta: float = 0.0
    alpha: float = 0.0
    limit: float = math.inf
    enabled: bool = True
    budget_fraction: float = 0.5
    exchange_every: int = 1
    peer_timeout_s: float = 0.0
    mobility_margin: float = 1.5

    def __post_init__(self) -> None:
        for name in ('initial_J', 'desired_J', 'beta', 'alpha', 'limit', 'budget_fraction', 'peer_timeout_s'):
            value = float(getattr(self, name))
            if math.isnan(value) or value < 0.0:
                raise ValueError(f'tank parameter {name} must be >= 0, got {value!r}')
            setattr(self, name, value)
        if self.desired_J <= 0.0:
            raise ValueError(f'tank parameter desired_J must be > 0, got {self.desired_J!r}')
        if not math.isfinite(self.initial_J):
            raise ValueError('tank parameter initial_J must be finite')
        if self.beta > 1.0:
            raise ValueError(f'tank parameter beta must be in [0, 1], got {self.beta!r}')
        if not (float(self.mobility_margin) >= 1.0 and math.isfinite(float(self.mobility_margin))):
            raise ValueError(f'tank parameter mobility_margin must be a finite number >= 1, got {self.mobility_margin!r}')
        self.mobility_margin = float(self.mobility_margin)
        if not 0.0 < self.budget_fraction <= 1.0:
            raise ValueError(f'tank parameter budget_fraction must be in (0, 1], got {self.budget_fraction!r}')
        self.enabled = bool(self.enabled)
        if isinstance(self.exchange_every, bool) or int(self.exchange_every) != self.exchange_every \
                or self.exchange_every < 1:
            raise ValueError(f'tank parameter exchange_every must be an integer >= 1, got {self.exchange_every!r}')
        self.exchange_every = int(self.exchange_every)

    @classmethod
    def from_dict(cls, values: dict) -> 'TankConfig':
        """Build from a scenario mapping; unknown keys are an error naming them."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f'unknown tank parameter(s) {unknown}; known: {sorted(known)}')
        return cls(**values)

    @classmethod
    def from_section(cls, tanks, side: str) -> 'TankConfig':
        """``side`` ('master' or 'slave') of the scenario's typed ``tanks`` section (scenario_model.Tanks);
        a side without its own ``enabled`` follows ``tanks.enabled``."""
        values = dict(getattr(tanks, side))
        if values['enabled'] is None:
            values['enabled'] = tanks.enabled
        return cls(**values)


@dataclass
class TankLedger:
    """Cumulative energy bookkeeping of one tank, in joules."""

    initial: float = 0.0
    harvested: float = 0.0   # taken from the operator by the level controller (2.14)
    received: float = 0.0    # E_j^+ summed (2.12)
    sent: float = 0.0        # E_j^- summed (2.13)
    reclaimed: float = 0.0   # sent, lost in the channel, acknowledged as lost and booked back
    metered: float = 0.0     # Delta E_j summed (2.10)/(2.11): work of the tank-limited command on the world
    saturated_samples: int = 0
    samples: int = 0
    min_level: float = field(default=math.inf)


class EnergyTank:
    """An energy tank, (2.10)-(2.18). See the module docstring for the order of calls."""

    def __init__(self, config: TankConfig) -> None:
        self.config = config
        self.level = config.initial_J if config.enabled else 0.0   # E_j(k bar)
        self.ledger = TankLedger(initial=self.level, min_level=self.level)
        self.last_scale = 1.0          # k_s (times the budget guard) of the last saturation
        self.last_saturated = False

    # ------------------------------------------------------------------ metering
    @staticmethod
    def meter(command: np.ndarray, displacement: np.ndarray) -> float:
        """Delta E = tau(k bar)^T [q(k) - q(k-1)]  (2.11), or f^T [p(k) - p(k-1)] (2.10).

        ``command`` is the (constant) command held over the sample; positive
        Delta E is energy the command gave to the physical world.
        """
        c = np.asarray(command, dtype=float).ravel()
        d = np.asarray(displacement, dtype=float).ravel()
        if c.shape != d.shape:
            raise ValueError(f'command {c.shape} and displacement {d.shape} differ in size')
        return float(c @ d)

    # ------------------------------------------------------------------ exchange
    def exchange(self, received_J: float, metered_J: float, harvested_J: float = 0.0,
                 peer_alive: bool = True, reclaimed_J: float = 0.0) -> float:
        """One sample of (2.12) and (2.13); returns E_j^-(k), the energy to send.

        E_j(k) = E_j(k bar) + E_j^+(k) - Delta E_j(k) (+ level-controller harvest, + energy
        sent earlier and acknowledged as lost, ``reclaimed_J``),
        E_j^-(k) = beta E_j(k) (SETP, Remark 1) when E_j(k) > 0, and
        E_j(k+1 bar) = E_j(k) - E_j^-(k). Nothing is sent while ``peer_alive`` is False.
        """
        for name, value in (('received_J', received_J), ('metered_J', metered_J),
                            ('harvested_J', harvested_J), ('reclaimed_J', reclaimed_J)):
            if not math.isfinite(value):
                raise ValueError(f'{name} must be finite, got {value!r}')
        if received_J < 0.0 or reclaimed_J < 0.0:
            raise ValueError(f'received and reclaimed energy must be >= 0, got {received_J!r}, {reclaimed_J!r}')
        led = self.ledger
        led.samples += 1
        led.metered += metered_J
        if not self.config.enabled:
            return 0.0
        led.received += received_J
        led.reclaimed += reclaimed_J
        led.harvested += harvested_J
        level = self.level + received_J + reclaimed_J - metered_J + harvested_J   # (2.12)
        exchange = peer_alive and (led.samples - 1) % self.config.exchange_every == 0
        sent = self.config.beta * level if (level > 0.0 and exchange) else 0.0   # (2.13), E^- = beta E
        led.sent += sent
        self.level = level - sent                                         # E(k+1 bar)
        led.min_level = min(led.min_level, self.level)
        return sent

    # ------------------------------------------------------------------ saturation
    def saturate(self, command: np.ndarray, velocity: np.ndarray | None = None,
                 dt: float | None = None, mobility: np.ndarray | None = None,
                 drift: np.ndarray | None = None) -> np.ndarray:
        """Saturated command tau*_j, (2.15)-(2.17), from the level E_j(k+1 bar).

        (2.15): tau_1 = 0 if E <= 0, else k_s tau with k_s = min(1, E / E_d);
        (2.16)/(2.17): the magnitude is then limited component-wise to tau_lim,
        keeping the sign. With ``velocity`` and ``dt`` the one-sample budget
        guard of the module docstring applies; ``mobility`` (an upper bound of
        M^-1, n x n) and ``drift`` (n, the acceleration without the command) make
        its prediction include the sample's acceleration: the work c a + c^2 b of
        the command scaled by c, with a = dt tau.qdot + dt^2 |tau.drift| and
        b = dt^2 tau^T M^-1 tau, is kept below the budget. Gravity compensation
        must not be passed here (Remark 4): the caller adds it after saturation.
        """
        tau = np.asarray(command, dtype=float)
        if not np.isfinite(tau).all():
            raise ValueError('command to saturate must be finite')
        cfg = self.config
        if not cfg.enabled:
            self.last_scale, self.last_saturated = 1.0, False
            return tau.copy()
        level = self.level
        scale = 0.0 if level <= 0.0 else min(1.0, level / cfg.desired_J)     # (2.15a), (2.15b)
        out = scale * tau
        limit = cfg.limit
        if math.isfinite(limit):
            out = np.sign(out) * np.minimum(np.abs(out), limit)              # (2.16), (2.17)
        if velocity is not None and dt is not None and level > 0.0:
            u = out.ravel()
            a = float(u @ np.asarray(velocity, dtype=float).ravel()) * dt
            b = 0.0
            if drift is not None:
                a += dt * dt * abs(float(u @ np.asarray(drift, dtype=float).ravel()))
            if mobility is not None:
                b = max(dt * dt * float(u @ (np.asarray(mobility, dtype=float) @ u)), 0.0)
            if not (math.isfinite(a) and math.isfinite(b)):
                raise ValueError('budget guard: velocity, mobility and drift must be finite')
            budget = cfg.budget_fraction * level
            if a + b > budget:
                # largest c in [0, 1] with c a + c^2 b <= budget (a may be negative: then c = 1 may fit)
                if b > 0.0:
                    c = 2.0 * budget / (a + math.sqrt(a * a + 4.0 * b * budget))
                else:
                    c = budget / a
                out = out * min(max(c, 0.0), 1.0)
        nominal = float(np.abs(tau).max()) if tau.size else 0.0
        achieved = float(np.abs(out).max()) if out.size else 0.0
        self.last_scale = achieved / nominal if nominal > 0.0 else 1.0
        self.last_saturated = bool((np.abs(out) < np.abs(tau) * (1.0 - 1e-12)).any())
        if self.last_saturated:
            self.ledger.saturated_samples += 1
        return out

    # ------------------------------------------------------------------ level controller
    def level_controller(self, velocity: np.ndarray) -> np.ndarray:
        """f_LC of (2.14): -alpha (E_d - E) pdot_m while E < E_d, zero otherwise.

        The damping force is limited to the tank's command limit (Remark 3:
        alpha is chosen by the force the master can exert).
        """
        v = np.asarray(velocity, dtype=float)
        cfg = self.config
        if not cfg.enabled or cfg.alpha == 0.0 or self.level >= cfg.desired_J:
            return np.zeros_like(v)
        f = -cfg.alpha * (cfg.desired_J - self.level) * v
        if math.isfinite(cfg.limit):
            f = np.clip(f, -cfg.limit, cfg.limit)
        return f

    # ------------------------------------------------------------------ run-time settings
    # name -> description; the level is kept on a change
    RUNTIME = {
        'desired_J': 'desired level E_d [J], the knee of k_s in (2.15b); > 0',
        'beta': 'SETP fraction sent to the other tank each exchange (2.13); in [0, 1]',
        'alpha': 'level-controller rate of (2.14); >= 0, 0 = off',
        'limit': 'command magnitude limit tau_lim of (2.16)/(2.17); >= 0, inf = none',
    }
    _BOUNDS = {'desired_J': (0.0, None, True), 'beta': (0.0, 1.0, False),   # (lowest, highest, lowest excluded)
               'alpha': (0.0, None, False), 'limit': (0.0, None, False)}

    def runtime_parameters(self) -> dict[str, float]:
        return {k: float(getattr(self.config, k)) for k in self.RUNTIME}

    def _changed(self, changes: dict) -> TankConfig:
        """The configuration with ``changes``; ValueError naming the first refused key."""
        refuse_unknown(changes, self.RUNTIME)
        values = {}
        for key, value in changes.items():
            if key == 'limit' and isinstance(value, float) and value == math.inf:
                values[key] = math.inf
            else:
                values[key] = real(key, value, *self._BOUNDS[key])
        return replace(self.config, **values)

    def check_parameters(self, changes: dict[str, float]) -> None:
        """Refuse (ValueError) a change of E_d, beta, alpha or the limit that is unknown or out of bounds."""
        self._changed(changes)

    def apply_parameters(self, changes: dict[str, float]) -> None:
        """Change E_d, beta, alpha and/or the limit while running, all or none; the level is kept."""
        self.config = self._changed(changes)

    # ------------------------------------------------------------------ checks
    def balance_error(self) -> float:
        """level - (initial + harvested + received + reclaimed - sent - metered); zero to rounding."""
        led = self.ledger
        if not self.config.enabled:
            return self.level
        return self.level - (led.initial + led.harvested + led.received + led.reclaimed - led.sent - led.metered)
