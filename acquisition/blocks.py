"""Typed blocks of data, as sources yield them and sinks (run writer, viewers) consume them.

Times are run-relative seconds (float64). A block is immutable; its arrays are
whatever the source handed over (the run writer copies what it keeps). An
:class:`EventBlock` is a marker (a trigger, a limit alarm) that a sink or any thread
hands to every sink with :meth:`~torsionlab.acquisition.recorder.Recorder.post`.

Examples
--------
>>> import numpy as np
>>> from torsionlab.acquisition.blocks import EdgeBlock, SampledBlock
>>> block = SampledBlock("acc", t0=0.5, fs=1000.0, samples=np.zeros(100))
>>> block.t_end
0.6
>>> EdgeBlock("enc", np.array([80_000_000, 160_000_000]), timebase_hz=80e6).timestamps()
array([1., 2.])
>>> EventBlock(2.5, "limit exceeded", channel="acc").text(256)
'acc: limit exceeded'
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torsionlab._validate import finite

__all__ = [
    "DROP_COUNTERS",
    "FRAME_DTYPE",
    "FRAME_FLAGS",
    "Block",
    "CountBlock",
    "EdgeBlock",
    "EventBlock",
    "FrameBlock",
    "SampledBlock",
    "SignalBlock",
    "block_channel",
    "block_size",
    "drop_counter",
    "make_frames",
]

#: One CAN or CAN FD frame. ``dlc`` is the number of data bytes (0 ... 64), as in
#: python-can's ``Message.dlc``; ``data`` holds them left-aligned, zero-padded.
FRAME_DTYPE = np.dtype(
    [
        ("timestamp", "<f8"),
        ("arbitration_id", "<u4"),
        ("is_extended", "?"),
        ("is_remote", "?"),
        ("is_error", "?"),
        ("is_fd", "?"),
        ("bitrate_switch", "?"),
        ("error_state_indicator", "?"),
        ("is_rx", "?"),
        ("dlc", "u1"),
        ("data", "u1", (64,)),
    ]
)

#: The boolean fields of :data:`FRAME_DTYPE`.
FRAME_FLAGS: tuple[str, ...] = tuple(
    n for n in FRAME_DTYPE.names or () if FRAME_DTYPE[n] == np.bool_
)


@dataclass(frozen=True)
class SampledBlock:
    """Consecutive samples of one channel.

    Parameters
    ----------
    channel : str
        Channel name.
    t0 : float
        Time of the first sample in s.
    fs : float
        Sample rate in Hz.
    samples : numpy.ndarray
        1-D samples in the channel's unit.
    """

    channel: str
    t0: float
    fs: float
    samples: np.ndarray

    @property
    def t_end(self) -> float:
        """Time just after the last sample, ``t0 + n / fs``, in s."""
        return self.t0 + self.samples.shape[0] / self.fs

    def times(self) -> np.ndarray:
        """Time of every sample in s (float64)."""
        return self.t0 + np.arange(self.samples.shape[0]) / self.fs


@dataclass(frozen=True)
class EdgeBlock:
    """Edge times of one encoder, as float64 seconds or integer counter ticks.

    Parameters
    ----------
    channel : str
        Encoder name.
    edges : numpy.ndarray
        Edge times: float seconds, or integer ticks when ``timebase_hz`` is given.
    timebase_hz : float, optional
        Counter frequency in Hz for tick edges.
    tick_offset : int
        Counter value at run time 0.
    """

    channel: str
    edges: np.ndarray
    timebase_hz: float | None = None
    tick_offset: int = 0

    def timestamps(self) -> np.ndarray:
        """Edge times in s (float64)."""
        if self.timebase_hz is None:
            return np.asarray(self.edges, dtype=np.float64)
        return (np.asarray(self.edges, dtype=np.int64) - self.tick_offset) / self.timebase_hz


@dataclass(frozen=True)
class FrameBlock:
    """Raw CAN frames of one bus, a structured array of :data:`FRAME_DTYPE`."""

    bus: str
    frames: np.ndarray


@dataclass(frozen=True)
class SignalBlock:
    """Decoded values of one CAN signal: times in s and values in the signal's unit."""

    bus: str
    signal: str
    t: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class CountBlock:
    """``n`` more of a drop or rejection counter of a channel (``runfile.format.COUNTER_NAMES``)."""

    channel: str
    counter: str
    n: int = 1


@dataclass(frozen=True)
class EventBlock:
    """A marker at run time ``t`` s: a trigger, a limit alarm, an operator's note.

    Parameters
    ----------
    t : float
        Run time of the event in s (finite).
    label : str
        What happened, e.g. ``"trigger start at 1503 rpm"``.
    channel : str
        The channel it concerns, ``""`` for the whole run.

    Raises
    ------
    ValueError
        If ``t`` is not a finite number (in the thread that makes the block, not in
        the recording's).
    """

    t: float
    label: str
    channel: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", finite("t", self.t))

    def text(self, max_bytes: int) -> str:
        """The label, after ``"channel: "`` when it has one, cut to at most ``max_bytes``
        UTF-8 bytes with an ellipsis (the run file's ``EVENT_LABEL_BYTES``).

        Examples
        --------
        >>> EventBlock(1.0, "x" * 300).text(10)
        'xxxxxxx…'
        """
        text = f"{self.channel}: {self.label}" if self.channel else self.label
        if len(text.encode()) <= max_bytes:
            return text
        ellipsis = "…" if max_bytes >= len("…".encode()) else ""
        room = max_bytes - len(ellipsis.encode())
        # cut on a character boundary: the bytes of a character cut in two are dropped
        return text.encode()[:room].decode(errors="ignore") + ellipsis


Block = SampledBlock | EdgeBlock | FrameBlock | SignalBlock | CountBlock | EventBlock

#: The run file counter of each kind of data block a full queue or buffer drops.
_DROP_COUNTERS: dict[type, str] = {
    SampledBlock: "dropped_samples",
    EdgeBlock: "dropped_edges",
    FrameBlock: "dropped_frames",
}
#: The counters of dropped data (:func:`drop_counter`).
DROP_COUNTERS: frozenset[str] = frozenset(_DROP_COUNTERS.values())


def drop_counter(block: Block) -> str | None:
    """The counter a dropped block counts in (``dropped_samples``, ``dropped_edges``,
    ``dropped_frames``); None for blocks whose loss is not counted (decoded signals follow
    their frames; counter updates; events).

    Examples
    --------
    >>> drop_counter(SampledBlock("acc", t0=0.0, fs=10.0, samples=np.zeros(3)))
    'dropped_samples'
    """
    return _DROP_COUNTERS.get(type(block))


def block_channel(block: Block) -> str:
    """The channel or bus a block belongs to."""
    return block.bus if isinstance(block, FrameBlock | SignalBlock) else block.channel


def block_size(block: Block) -> int:
    """Samples, edges, frames or values in a block (0 for counter updates and events)."""
    if isinstance(block, SampledBlock):
        return int(block.samples.shape[0])
    if isinstance(block, EdgeBlock):
        return int(block.edges.shape[0])
    if isinstance(block, FrameBlock):
        return int(block.frames.shape[0])
    if isinstance(block, SignalBlock):
        return int(np.asarray(block.t).shape[0])
    return 0


def make_frames(
    timestamps: np.ndarray | list[float],
    arbitration_ids: np.ndarray | list[int],
    data: list[bytes],
    **flags: np.ndarray | list[bool] | bool,
) -> np.ndarray:
    """Build a :data:`FRAME_DTYPE` array from columns.

    Parameters
    ----------
    timestamps : array_like
        Frame times in s.
    arbitration_ids : array_like
        CAN identifiers.
    data : list of bytes
        Payload of each frame (0 ... 64 bytes); sets ``dlc``.
    **flags
        Any boolean field of :data:`FRAME_DTYPE` (``is_extended``, ``is_fd``, ...),
        per frame or one value for all.

    Returns
    -------
    numpy.ndarray
        Structured array of :data:`FRAME_DTYPE`.

    Examples
    --------
    >>> frames = make_frames([0.0, 0.01], [0x17C, 0x17C], [b"\\x01\\x02", b"\\x03"])
    >>> frames["dlc"].tolist(), frames["data"][0, :3].tolist()
    ([2, 1], [1, 2, 0])
    """
    n = len(data)
    frames = np.zeros(n, dtype=FRAME_DTYPE)
    frames["timestamp"] = timestamps
    frames["arbitration_id"] = arbitration_ids
    for i, payload in enumerate(data):
        if len(payload) > 64:
            raise ValueError(f"data[{i}] has {len(payload)} bytes; a CAN FD frame holds at most 64")
        frames["dlc"][i] = len(payload)
        frames["data"][i, : len(payload)] = np.frombuffer(payload, dtype=np.uint8)
    for flag, value in flags.items():
        if flag not in FRAME_FLAGS:
            raise ValueError(f"{flag=} is not a boolean field of a CAN frame")
        frames[flag] = value
    return frames
