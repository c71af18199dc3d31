"""Live sources: registered by name, one reader thread each, yielding typed blocks.

A source type is a subclass of :class:`Source` registered under a name in the
``torsionlab.sources`` entry point group (see ``pyproject.toml``), so a package
can add a DAQ adapter without touching torsionlab. A bench configuration's
``[[source]]`` names the type; the sensors that name the source in their
``live`` binding are the channels it feeds.

As in python-can's ``BusABC``, the public :meth:`Source.read` checks the state and
calls the private hook :meth:`Source._read_blocks` that a source implements.
"""

from __future__ import annotations

import contextlib
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from importlib import metadata
from typing import Any, ClassVar, TypeVar

from torsionlab.acquisition.benchconfig import SensorConfig, SourceConfig
from torsionlab.acquisition.blocks import Block
from torsionlab.errors import ConfigError, SourceError

__all__ = ["ENTRY_POINT_GROUP", "Source", "call_within", "open_source", "source_types"]

ENTRY_POINT_GROUP = "torsionlab.sources"

_T = TypeVar("_T")


def call_within(
    seconds: float, call: Callable[[], _T], late: Callable[[_T], object] = lambda _: None
) -> _T:
    """``call()``, if it returns within ``seconds``.

    The call runs in a daemon thread, so one that never returns holds up nothing;
    should it return after all, ``late`` gets its result (to close a bus nobody
    took). An exception of ``call`` in time is raised here.

    Raises
    ------
    TimeoutError
        If ``call`` has not returned within ``seconds``.

    Examples
    --------
    >>> call_within(1.0, lambda: 42)
    42
    """
    outcome: list[tuple[bool, Any]] = []  # (returned, its result or exception)
    lock = threading.Lock()
    returned = threading.Event()
    given_up = False

    def run() -> None:
        try:
            result: tuple[bool, Any] = (True, call())
        except BaseException as exc:
            result = (False, exc)
        with lock:
            if given_up:
                if result[0]:
                    with contextlib.suppress(Exception):  # nobody is left to tell
                        late(result[1])
                return
            outcome.append(result)
        returned.set()

    threading.Thread(target=run, name="python-can call", daemon=True).start()
    returned.wait(seconds)
    with lock:
        if not outcome:
            given_up = True
            raise TimeoutError(f"no answer within {seconds:g} s")
    ok, value = outcome[0]
    if not ok:
        raise value
    return value


class Source(ABC):
    """A live source of blocks.

    Parameters
    ----------
    config : SourceConfig
        The ``[[source]]`` entry: name, type and options.
    sensors : sequence of SensorConfig
        The sensors this source feeds (their ``live.source`` is this source).
    """

    type_name: ClassVar[str] = ""

    def __init__(self, config: SourceConfig, sensors: Sequence[SensorConfig]) -> None:
        self.config = config
        self.name = config.name
        self.sensors = list(sensors)
        self._started = False
        self._stopped = False

    def start(self, origin_epoch: float) -> None:
        """Open the device or bus; called once before the first :meth:`read`.

        ``origin_epoch`` is run time 0 as POSIX time (s): sources whose clock is
        absolute (python-can timestamps) subtract it.
        """
        self.origin_epoch = origin_epoch
        self._start()
        self._started = True

    def read(self, timeout: float) -> list[Block]:
        """Blocks that arrived within ``timeout`` s (possibly none).

        Raises
        ------
        SourceError
            If the source failed (device lost, bus off, ...).
        """
        if not self._started or self._stopped:
            raise SourceError("source is not running", where=self.name)
        return self._read_blocks(timeout)

    @property
    def finite(self) -> bool:
        """True for a source that ends by itself (a replay, a timed virtual run)."""
        return False

    @property
    def finished(self) -> bool:
        """True when a finite source has delivered everything."""
        return False

    def stop(self) -> None:
        """Close the device or bus; safe to call more than once."""
        if not self._stopped:
            self._stopped = True
            self._stop()

    def _start(self) -> None:  # noqa: B027 - optional hook, most sources need no opening
        """Hook: open the device."""

    def _stop(self) -> None:  # noqa: B027 - optional hook
        """Hook: close the device."""

    @abstractmethod
    def _read_blocks(self, timeout: float) -> list[Block]:
        """Hook: return the blocks that arrived within ``timeout`` s."""


def source_types() -> dict[str, metadata.EntryPoint]:
    """Source types registered in the ``torsionlab.sources`` entry point group (not loaded)."""
    return {entry.name: entry for entry in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def open_source(config: SourceConfig, sensors: Sequence[SensorConfig]) -> Source:
    """Create the source a ``[[source]]`` entry describes.

    Raises
    ------
    ConfigError
        If no source type of that name is registered.
    """
    types = source_types()
    if config.type not in types:
        known = ", ".join(sorted(types)) or "none"
        raise ConfigError(
            f"unknown source type {config.type!r} (registered: {known})",
            where=f"source {config.name!r}",
        )
    source_type: type[Source] = types[config.type].load()
    return source_type(config, sensors)
