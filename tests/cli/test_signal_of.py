"""A signal that compiled code turned into a SystemError still ends a run as a signal."""

from __future__ import annotations

from conesim.cli import common
from conesim.cli.common import Terminated, signal_of


def test_signal_of_finds_the_signal_behind_a_system_error(monkeypatch) -> None:
    # numba raises SystemError("... returned a result with an exception set") with the
    # handler's exception as its cause; a bare SystemError maps to the pending signal.
    t = Terminated()
    try:
        try:
            raise t
        except Terminated as inner:
            raise SystemError("returned a result with an exception set") from inner
    except SystemError as e:
        assert signal_of(e) is t
    monkeypatch.setattr(common, "_pending", KeyboardInterrupt())
    assert signal_of(SystemError("x")) is common._pending  # noqa: SLF001
    monkeypatch.setattr(common, "_pending", None)
    assert signal_of(SystemError("x")) is None  # a real SystemError stays one
    assert signal_of(ValueError("x")) is None
