"""The live CAN source's waits on python-can are bounded: a bus that never opens is refused in
one line naming the source (and closed should it open later), a shutdown that never returns
is left behind; reads wait at most their timeout on python-can's virtual bus."""

from __future__ import annotations

import threading

import can
import pytest

from torsionlab.acquisition.acquire import live_sources
from torsionlab.acquisition.sources import can as can_source
from torsionlab.errors import SourceError

from support.bench import config
from support.viewers import bounded

BUS = (
    '[[source]]\nname = "bus"\ntype = "can"\ninterface = "virtual"\nchannel = "tl-can-test"\n'
    '[[sensor]]\nname = "can0"\nkind = "can"\nlive = { source = "bus" }\n'
)


@pytest.fixture
def source(tmp_path):
    (found,) = live_sources(config(tmp_path, BUS))
    return found


class HangingBus:
    """A python-can interface whose driver blocks in the constructor until released."""

    release = threading.Event()
    shut = threading.Event()

    def __init__(self, **options):
        HangingBus.release.wait(30)

    def shutdown(self):
        HangingBus.shut.set()


def test_a_bus_that_never_opens_is_refused_in_time(monkeypatch, source):
    monkeypatch.setattr(can_source, "OPEN_TIMEOUT_S", 0.2)
    monkeypatch.setattr(can, "Bus", HangingBus)
    HangingBus.release.clear()
    HangingBus.shut.clear()
    with pytest.raises(SourceError) as info:
        bounded(lambda: source.start(0.0), 10)
    assert str(info.value) == (
        "cannot open the CAN bus: the interface did not answer within 0.2 s (source 'bus')"
    )
    HangingBus.release.set()  # the driver opens after all: the late bus is shut down
    assert HangingBus.shut.wait(5)


def test_a_shutdown_that_never_returns_is_left_behind(monkeypatch, source):
    monkeypatch.setattr(can_source, "SHUTDOWN_TIMEOUT_S", 0.2)
    source.start(0.0)
    bus = source._bus
    never = threading.Event()
    monkeypatch.setattr(bus, "shutdown", lambda: never.wait(30))
    bounded(source.stop, 10)
    never.set()
    can.interfaces.virtual.VirtualBus.shutdown(bus)


def test_a_read_waits_at_most_its_timeout(source):
    source.start(0.0)
    try:
        assert bounded(lambda: source.read(timeout=0.1), 10) == []  # nothing on the bus
    finally:
        source.stop()


def test_an_open_error_in_time_is_the_drivers_own(monkeypatch, source):
    def refuse(**options):
        raise can.CanInterfaceNotImplementedError("no such driver")

    monkeypatch.setattr(can, "Bus", refuse)
    with pytest.raises(SourceError, match="cannot open the CAN bus: no such driver") as info:
        source.start(0.0)
    assert info.value.where == "source 'bus'"
