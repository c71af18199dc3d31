"""What happens to blocks between a source and the sinks, for live recording and import alike.

* A tacho's sampled pulse train becomes edge times (two-level hysteresis,
  sub-sample interpolation, given or automatic levels;
  :mod:`~torsionlab.acquisition.pulses`). With automatic levels, edges are held
  back until the pulse train is recognised: :meth:`SensorPipeline.flush` hands
  over the rest at the end of a stream, :meth:`SensorPipeline.finish` also refuses
  a tacho that never gave a pulse.
* Raw CAN frames are kept and, where the bus has a signal database, decoded
  into signal series; unknown ids and decoding failures are counted.
* Blocks for channels the configuration does not declare are refused.
"""

from __future__ import annotations

import numpy as np

from torsionlab.acquisition.benchconfig import BenchConfig, SensorConfig
from torsionlab.acquisition.blocks import (
    Block,
    CountBlock,
    EdgeBlock,
    EventBlock,
    FrameBlock,
    SampledBlock,
    SignalBlock,
    block_channel,
)
from torsionlab.acquisition.candecode import CanDecoder
from torsionlab.acquisition.pulses import PulseEdgeDetector
from torsionlab.errors import SourceError

__all__ = ["SensorPipeline"]


class SensorPipeline:
    """Turns source blocks into run-file blocks for the sensors of a configuration.

    Parameters
    ----------
    config : BenchConfig
        The bench configuration (tacho levels, CAN databases).
    """

    def __init__(self, config: BenchConfig) -> None:
        self.sensors: dict[str, SensorConfig] = {s.name: s for s in config.sensors}
        self._tachos: dict[str, PulseEdgeDetector] = {}
        self._decoders: dict[str, CanDecoder] = {}
        for sensor in config.sensors:
            if sensor.kind == "can" and sensor.database_path is not None:
                spec = sensor.spec
                self._decoders[sensor.name] = CanDecoder(
                    getattr(spec, "database_text", ""), str(sensor.database_path)
                )

    def process(self, block: Block) -> list[Block]:
        """The blocks to write for one block from a source.

        Raises
        ------
        SourceError
            If the block is for a channel the configuration does not declare, or a
            tacho's pulses are not resolved by its sample rate.
        """
        if isinstance(block, EventBlock):  # a source's marker: for the run, not a channel
            return [block]
        channel = block_channel(block)
        if channel not in self.sensors:
            raise SourceError(
                "data for a channel the bench configuration does not declare", where=channel
            )
        sensor = self.sensors[channel]
        if isinstance(block, SampledBlock) and sensor.kind == "tacho":
            return [
                EdgeBlock(channel, self._tacho(sensor, block.fs).process(block.t0, block.samples))
            ]
        if isinstance(block, FrameBlock):
            return [block, *self._frame_counts(block), *self._decode(block)]
        return [block]

    def _tacho(self, sensor: SensorConfig, fs: float) -> PulseEdgeDetector:
        """The edge detector of a tacho, made for the pulse train's sample rate."""
        detector = self._tachos.get(sensor.name)
        if detector is None or detector.fs != fs:
            detector = PulseEdgeDetector(
                fs,
                low=sensor.threshold_low,
                high=sensor.threshold_high,
                edge=getattr(sensor.spec, "edge", "rising"),
                min_peak_to_peak=sensor.min_peak_to_peak,
                name=sensor.name,
            )
            self._tachos[sensor.name] = detector
        return detector

    @staticmethod
    def _frame_counts(block: FrameBlock) -> list[Block]:
        errors = int(np.count_nonzero(block.frames["is_error"]))
        return [CountBlock(block.bus, "error_frames", errors)] if errors else []

    def _decode(self, block: FrameBlock) -> list[Block]:
        decoder = self._decoders.get(block.bus)
        if decoder is None:
            return []
        result = decoder.decode(block.frames)
        bus = block.bus
        out: list[Block] = [SignalBlock(bus, name, t, v) for name, (t, v) in result.series.items()]
        if result.unknown:
            out.append(CountBlock(bus, "unknown_frames", result.unknown))
        if result.errors:
            out.append(CountBlock(bus, "decode_errors", result.errors))
        return out

    def flush(self, channel: str | None = None) -> list[Block]:
        """Edge blocks the tachos (or the tacho ``channel``) still hold, at the end of a stream.

        Raises
        ------
        SourceError
            If a tacho's pulses are not resolved by its sample rate.
        """
        names = list(self._tachos) if channel is None else [channel]
        out: list[Block] = []
        for name in names:
            detector = self._tachos.get(name)
            edges = detector.flush() if detector is not None else np.empty(0)
            if edges.size:
                out.append(EdgeBlock(name, edges))
        return out

    def finish(self) -> list[Block]:
        """Checks at the end of a recording or import; the edge blocks still held back.

        Raises
        ------
        SourceError
            If a tacho never gave a pulse (the shaft never turned, or its levels are wrong).
        ConfigError
            If a CAN database never matched a frame.
        """
        out = self.flush()
        for detector in self._tachos.values():
            detector.finish()  # what flush held back has come out: only the check is left
        for decoder in self._decoders.values():
            decoder.check()
        return out
