"""A person at the master: operator devices that move the hand's reference (ROS-free).

The scripted operator of the transport (:class:`~.haptic.HapticMaster`, thesis 4.1.4)
is a PI(D) hand that tracks a reference handle position: the circle of 4.1.4 in the
virtual plane, at the depth that asks for ``grasp_force_N`` (2.2.1). With a device
(``master.operator.device``: ``joy`` or ``twist``) a :class:`DeviceReference` moves
that reference instead, and everything else stays: the hand's PI on the device, the
virtual plane, the reflection (2.6), the tank and its saturation (2.10)-(2.18).

From the newest good device sample it takes

* the desired object velocity in the virtual plane's (e1, e2) (``haptic.plane_axes``):
  the reference handle moves at it / ``velocity_scale``, so the slaves are sent it,
  as with the scripted circle;
* a rate of the grasp force asked for: the reference depth is (grasp asked for) /
  k_plane, the grasp starting as the scripted one (``initial_grasp_N`` ramped to
  ``grasp_force_N``) and kept within the device's [``grasp_min_N``, ``grasp_max_N``].

Rules (:meth:`DeviceReference.update`, once per master sample, at the node's clock):

* before the first good sample the reference stands still (the grasp comes in as
  scripted) and the clutch stays closed;
* deadman released (``joy``), or no good sample for ``device_timeout_s`` (stale) ->
  the reference stops (grasp kept) and the master's clutch opens
  (``MasterSide.set_clutch(False)``): the slaves are sent zero velocity and the grasp
  force they last had, so they hold; deadman held and fresh again -> the clutch closes
  and its ramp blends the live commands back in, so nothing jumps;
* the force the operator would feel goes back to a gamepad as rumble (:meth:`DeviceReference.rumble`);
* a sample with non-finite values, too few axes or buttons, an axis outside [-1, 1] or a
  button other than 0/1 raises :class:`DeviceRejected` with a reason (the node counts
  it); the last good sample stays, so a bad sample never steps the torque.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from coop_teleop_description.scenario_model import DeviceInput, JoyDevice, Scenario, TwistDevice


class DeviceRejected(ValueError):
    """A device sample that is not used; ``reason`` names why (a rejection-count key)."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason


@dataclass(frozen=True)
class DeviceSample:
    """One good device sample, in the master's terms."""

    velocity: np.ndarray     # desired object velocity in the virtual plane's (e1, e2) [m/s]
    grasp_rate: float        # rate of the grasp force asked for [N/s]
    deadman: bool            # the operator drives (a device without a deadman: True)
    t_ns: int                # node clock when the sample arrived


def _bounded(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (limit / n) if n > limit else v


def joy_sample(cfg: JoyDevice, axes, buttons, t_ns: int) -> DeviceSample:
    """A ``sensor_msgs/Joy`` sample (``axes``, ``buttons``) mapped by ``cfg``; DeviceRejected if unusable."""
    a = np.asarray(axes, dtype=float).ravel()
    b = np.asarray(buttons).ravel()
    used_axes = [i for i in (cfg.axis_e1, cfg.axis_e2, cfg.grasp_axis) if i is not None]
    used_buttons = [i for i in (cfg.deadman_button, cfg.grasp_up_button, cfg.grasp_down_button) if i is not None]
    if a.size <= max(used_axes):
        raise DeviceRejected('joy_axes_size', f'{a.size} axes, the mapping reads axis {max(used_axes)}')
    if b.size <= max(used_buttons):
        raise DeviceRejected('joy_buttons_size', f'{b.size} buttons, the mapping reads button {max(used_buttons)}')
    if not np.all(np.isfinite(a)):
        raise DeviceRejected('joy_not_finite', f'axes {a.tolist()}')
    if np.any(np.abs(a) > 1.0):
        raise DeviceRejected('joy_axis_range', f'axes {a.tolist()}: the joy convention is [-1, 1]')
    if not np.all((b == 0) | (b == 1)):
        raise DeviceRejected('joy_button_value', f'buttons {b.tolist()}: expected 0 or 1')
    v = cfg.max_speed_mps * np.array([cfg.scale_e1 * a[cfg.axis_e1], cfg.scale_e2 * a[cfg.axis_e2]])
    if cfg.grasp_axis is not None:
        push = float(a[cfg.grasp_axis])
    else:
        push = sum(sign * float(b[i]) for sign, i in ((1.0, cfg.grasp_up_button), (-1.0, cfg.grasp_down_button))
                   if i is not None)
    return DeviceSample(_bounded(v, cfg.max_speed_mps), cfg.grasp_rate_N_s * push, bool(b[cfg.deadman_button]),
                        int(t_ns))


def twist_sample(cfg: TwistDevice, linear, t_ns: int) -> DeviceSample:
    """A ``geometry_msgs/Twist`` sample's linear part mapped by ``cfg``; DeviceRejected if unusable."""
    lin = np.asarray(linear, dtype=float).ravel()
    if lin.size != 3:
        raise DeviceRejected('twist_size', f'linear has {lin.size} values, expected 3')
    if not np.all(np.isfinite(lin)):
        raise DeviceRejected('twist_not_finite', f'linear {lin.tolist()}')
    v = _bounded(cfg.scale * lin[:2], cfg.max_speed_mps)
    return DeviceSample(v, cfg.grasp_rate_N_s * float(np.clip(lin[2], -1.0, 1.0)), True, int(t_ns))


RUMBLE_PERIOD_NS = 50_000_000   # at most one rumble command per 50 ms (node clock): a driver's pace, not the loop's


def rumble_intensity(cfg: JoyDevice, force) -> float:
    """Rumble intensity in [0, 1] for the force on the operator (``MasterSide.operator_force``):
    |force| / ``rumble_full_N``, clipped; 0 for a non-finite force or without rumble."""
    n = float(np.linalg.norm(np.asarray(force, dtype=float)))
    if cfg.rumble_full_N <= 0 or not np.isfinite(n):
        return 0.0
    return min(1.0, n / cfg.rumble_full_N)


class DeviceReference:
    """The hand's reference from a device; set as ``HapticMaster.reference_source`` (:func:`attach_device`)."""

    def __init__(self, kind: str, cfg: DeviceInput, master) -> None:
        self.kind, self.cfg, self.master = kind, cfg, master
        self.timeout_ns = int(round(cfg.device_timeout_s * 1e9))
        self.sample: DeviceSample | None = None
        self.live = False               # the device drives now (fresh, deadman held)
        self.status = 'waiting'         # waiting | driving | released | stale
        self._plane = np.zeros(2)       # reference handle position in (e1, e2) from the plane point [m]
        self._grasp_offset = 0.0        # what the device added to the scripted grasp [N]
        self._t = 0.0                   # model time the reference is integrated to [s]
        self.samples = 0                # good samples taken
        self._rumbled_ns = None         # node clock of the last rumble command
        self.entered = Counter()        # status -> how often the device entered it (released, stale: the clutch opened)

    def stats(self) -> dict:
        """What the summary reports (``operator_device``): the kind, the status now, the good samples
        taken, and how often the device entered each status (``released``/``stale``: the clutch opened
        for it; ``driving``: the operator took over)."""
        return {'kind': self.kind, 'status': self.status, 'samples': self.samples,
                **{f'entered_{s}': self.entered[s] for s in ('driving', 'released', 'stale')}}

    def rumble(self, force, t_ns: int) -> float | None:
        """The rumble intensity to send at ``t_ns`` for the force on the operator, or None (a twist
        device, no rumble, or less than RUMBLE_PERIOD_NS since the last one sent)."""
        if self.kind != 'joy' or self.cfg.rumble_full_N <= 0:
            return None
        if self._rumbled_ns is not None and t_ns - self._rumbled_ns < RUMBLE_PERIOD_NS:
            return None
        self._rumbled_ns = t_ns
        return rumble_intensity(self.cfg, force)

    def offer_joy(self, axes, buttons, t_ns: int) -> None:
        self.sample = joy_sample(self.cfg, axes, buttons, t_ns)
        self.samples += 1

    def offer_twist(self, linear, t_ns: int) -> None:
        self.sample = twist_sample(self.cfg, linear, t_ns)
        self.samples += 1

    def update(self, t_ns: int) -> bool:
        """At the master's sample ``t_ns`` (node clock): whether the clutch is to be closed."""
        s = self.sample
        if s is None:
            self.live, self.status = False, 'waiting'
            return True
        fresh = t_ns - s.t_ns <= self.timeout_ns
        self.live = fresh and s.deadman
        status = 'driving' if self.live else ('released' if fresh else 'stale')
        if status != self.status:
            self.entered[status] += 1
        self.status = status
        return self.live

    def grasp_asked(self, t: float) -> float:
        """The grasp force the operator asks for at model time ``t`` [N]."""
        lo, hi = self.cfg.grasp_min_N, self.cfg.grasp_max_N
        return min(hi, max(lo, self.master._target_grasp(t) + self._grasp_offset))

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Reference handle position and velocity at model time ``t`` (``HapticMaster._reference``)."""
        m = self.master
        e1, e2 = m.plane_axes
        v = np.zeros(2)
        if self.live:
            v = self.sample.velocity / m.velocity_scale
        dt = t - self._t
        if dt > 0.0:
            if self.live:
                self._plane = self._plane + v * dt
                base = m._target_grasp(t)
                asked = self.grasp_asked(t) + self.sample.grasp_rate * dt
                self._grasp_offset = min(self.cfg.grasp_max_N, max(self.cfg.grasp_min_N, asked)) - base
            self._t = t
        depth = self.grasp_asked(t) / m.k_plane
        p = m.plane_point + self._plane[0] * e1 + self._plane[1] * e2 - depth * m.normal
        return p, v[0] * e1 + v[1] * e2


def attach_device(sc: Scenario, model) -> DeviceReference | None:
    """The device ``master.operator.device`` names, set as the reference of the haptic master ``model``;
    None for the scripted operator (``model``) and the 1-DOF testbed."""
    if sc.kind != 'transport' or sc.master.operator.device == 'model':
        return None
    kind = sc.master.operator.device
    ref = DeviceReference(kind, getattr(sc.master.operator, kind), model)
    model.reference_source = ref
    return ref

