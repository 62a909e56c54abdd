"""Test helper: what every refused run-time change of a Tunable core must do."""

import pytest


def assert_refused(core, changes: dict, words) -> None:
    """``check_parameters`` and ``apply_parameters`` both refuse ``changes`` with a ValueError whose
    message holds every one of ``words``, and the core's parameters stay as they were (all or none)."""
    before = core.runtime_parameters()
    for call in (core.check_parameters, core.apply_parameters):
        with pytest.raises(ValueError) as exc:
            call(changes)
        for w in words:
            assert w in str(exc.value), str(exc.value)
        assert core.runtime_parameters() == before
