"""CAN buses live, through any python-can interface (socketcan, pcan, vector, kvaser, virtual, ...).

Options of a ``[[source]]`` with ``type = "can"``: ``interface`` and ``channel``
(required), ``bitrate``, ``fd``, ``data_bitrate`` and any other keyword python-can's
``Bus`` accepts for that interface. The CAN sensor that names the source in its
``live`` binding receives every frame; error frames are kept and counted, and
bus errors the interface reports (the bus state turning passive or bus-off) are
counted too.

python-can's timestamps are POSIX times; they become run times by subtracting
the recording's origin.

No wait on the interface is unbounded: opening the bus gets :data:`OPEN_TIMEOUT_S`
(a driver that hangs there is refused in one line naming the source), each read
waits at most the recorder's timeout (python-can's ``recv(timeout)``), and
shutting the bus down gets :data:`SHUTDOWN_TIMEOUT_S`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from typing import Any

import can
import numpy as np

from torsionlab.acquisition.benchconfig import SensorConfig, SourceConfig
from torsionlab.acquisition.blocks import FRAME_DTYPE, FRAME_FLAGS, Block, CountBlock, FrameBlock
from torsionlab.acquisition.sources import Source, call_within
from torsionlab.errors import ConfigError, SourceError

__all__ = ["OPEN_TIMEOUT_S", "SHUTDOWN_TIMEOUT_S", "CanSource", "frames_from_messages"]

_BATCH = 4096

#: Seconds python-can gets to open a bus.
OPEN_TIMEOUT_S = 10.0
#: Seconds python-can gets to shut a bus down.
SHUTDOWN_TIMEOUT_S = 5.0


def _shut_down(bus: can.BusABC) -> None:
    bus.shutdown()


def frames_from_messages(messages: Sequence[can.Message], origin_epoch: float = 0.0) -> np.ndarray:
    """python-can messages as a :data:`~torsionlab.acquisition.blocks.FRAME_DTYPE` array.

    Examples
    --------
    >>> import can
    >>> message = can.Message(timestamp=10.5, arbitration_id=0x17C, data=b"\\x01\\x02")
    >>> frames = frames_from_messages([message], origin_epoch=10.0)
    >>> float(frames["timestamp"][0]), int(frames["dlc"][0]), bool(frames["is_extended"][0])
    (0.5, 2, True)
    """
    n = len(messages)
    frames = np.zeros(n, FRAME_DTYPE)
    if n == 0:
        return frames
    # Attribute access is the cost here: few passes, flags packed into one integer.
    frames["timestamp"] = np.fromiter((m.timestamp for m in messages), np.float64, n)
    frames["timestamp"] -= origin_epoch
    frames["arbitration_id"] = np.fromiter((m.arbitration_id for m in messages), np.uint32, n)
    packed = np.fromiter(
        (
            m.is_extended_id
            | m.is_remote_frame << 1
            | m.is_error_frame << 2
            | m.is_fd << 3
            | m.bitrate_switch << 4
            | m.error_state_indicator << 5
            | m.is_rx << 6
            for m in messages
        ),
        np.uint8,
        n,
    )
    for bit, name in enumerate(FRAME_FLAGS):  # the order the generator above packs them in
        frames[name] = (packed >> bit) & 1
    payloads = [m.data if m.data is not None else b"" for m in messages]
    lengths = np.fromiter(map(len, payloads), np.int64, n)
    frames["dlc"] = lengths
    remote = frames["is_remote"]
    if remote.any():  # a remote frame requests dlc bytes and carries none
        frames["dlc"][remote] = [messages[int(i)].dlc for i in np.flatnonzero(remote)]
    width = int(lengths.max())
    if width:
        if (lengths == width).all():
            joined = b"".join(payloads)
        else:
            joined = b"".join(bytes(p).ljust(width, b"\0") for p in payloads)
        frames["data"][:, :width] = np.frombuffer(joined, np.uint8).reshape(n, width)
    return frames


class CanSource(Source):
    """A live CAN bus."""

    type_name = "can"

    def __init__(self, config: SourceConfig, sensors: Sequence[SensorConfig]) -> None:
        super().__init__(config, sensors)
        buses = [s for s in self.sensors if s.kind == "can"]
        if len(buses) != 1:
            raise ConfigError(
                f"a CAN source feeds exactly one sensor of kind 'can', {len(buses)} name it",
                where=f"source {self.name!r}",
            )
        self.bus_name = buses[0].name
        for key in ("interface", "channel"):
            if key not in config.options:
                raise ConfigError("is required", where=f"source {self.name!r}.{key}")
        self._options: dict[str, Any] = dict(config.options)
        self._bus: can.BusABC | None = None
        self._state: Any = None

    def _start(self) -> None:
        try:
            self._bus = call_within(OPEN_TIMEOUT_S, lambda: can.Bus(**self._options), _shut_down)
        except TimeoutError:
            raise SourceError(
                f"cannot open the CAN bus: the interface did not answer within "
                f"{OPEN_TIMEOUT_S:g} s",
                where=f"source {self.name!r}",
            ) from None
        except (can.CanError, OSError, ValueError, ImportError, TypeError) as exc:
            raise SourceError(
                f"cannot open the CAN bus: {exc}", where=f"source {self.name!r}"
            ) from None

    def _stop(self) -> None:
        if self._bus is not None:
            with contextlib.suppress(TimeoutError):  # a driver hanging here is left behind
                call_within(SHUTDOWN_TIMEOUT_S, self._bus.shutdown)

    def _read_blocks(self, timeout: float) -> list[Block]:
        assert self._bus is not None
        try:
            first = self._bus.recv(timeout)
            if first is None:
                return []
            messages = [first]
            while len(messages) < _BATCH:
                message = self._bus.recv(0.0)
                if message is None:
                    break
                messages.append(message)
        except can.CanError as exc:
            raise SourceError(f"CAN bus failed: {exc}", where=f"source {self.name!r}") from None
        blocks: list[Block] = [
            FrameBlock(self.bus_name, frames_from_messages(messages, self.origin_epoch))
        ]
        state = getattr(self._bus, "state", None)
        if state is not None and state != self._state:
            if state in (can.BusState.ERROR, can.BusState.PASSIVE):
                blocks.append(CountBlock(self.bus_name, "bus_errors", 1))
            self._state = state
        return blocks
