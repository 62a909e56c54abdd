"""The run-time parameter interface of the ROS-free cores (ROS-free itself).

A core that has parameters which may change while the graph runs (a tank's E_d, an arm
controller's gains, the operator scaling) is :class:`Tunable`: it lists them with their
current values, checks a batch of changes without changing anything, and applies a batch
all or none. The node helper :func:`coop_teleop_runtime.node_support.declare_runtime_parameters`
turns these into ROS parameters; the cores never see ROS.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

__all__ = ['Tunable', 'Prefixed', 'refuse_unknown']


class Tunable(Protocol):
    def runtime_parameters(self) -> dict[str, float]:
        """Every run-time parameter, name -> current value."""

    def check_parameters(self, changes: dict[str, float]) -> None:
        """Raise ValueError if a change is refused (an unknown name, a value out of its bounds,
        NaN), its message starting with the key and saying why (``'beta: must be <= 1, got 2.0'``);
        change nothing."""

    def apply_parameters(self, changes: dict[str, float]) -> None:
        """Check ``changes`` as :meth:`check_parameters` does, then apply all of them, or none
        (ValueError) if one is refused."""


def refuse_unknown(changes: Mapping[str, float], known) -> None:
    """ValueError naming the first key of ``changes`` that is not one of ``known``."""
    known = tuple(known)
    for key in changes:
        if key not in known:
            raise ValueError(f'{key}: not a run-time parameter; changeable: {", ".join(known)}')


class Prefixed:
    """The parameters of a :class:`Tunable` under ``prefix.`` (the master's ``tank.beta`` is its
    tank's ``beta``), with the errors naming the prefixed key."""

    def __init__(self, prefix: str, core: Tunable) -> None:
        self.prefix = prefix
        self.core = core

    @staticmethod
    def descriptions(prefix: str, descriptions: Mapping[str, str]) -> dict[str, str]:
        """``descriptions`` (name -> text) with the names under ``prefix.``."""
        return {f'{prefix}.{k}': v for k, v in descriptions.items()}

    def runtime_parameters(self) -> dict[str, float]:
        return {f'{self.prefix}.{k}': v for k, v in self.core.runtime_parameters().items()}

    def _inner_call(self, method, changes: Mapping[str, float]) -> None:
        """``method`` of the core with ``changes`` under the core's own names."""
        refuse_unknown(changes, self.runtime_parameters())
        try:
            method({k[len(self.prefix) + 1:]: v for k, v in changes.items()})
        except ValueError as exc:
            raise ValueError(f'{self.prefix}.{exc}') from None

    def check_parameters(self, changes: dict[str, float]) -> None:
        self._inner_call(self.core.check_parameters, changes)

    def apply_parameters(self, changes: dict[str, float]) -> None:
        self._inner_call(self.core.apply_parameters, changes)
