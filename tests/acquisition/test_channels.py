"""Channel declarations refuse bad arguments with messages naming them."""

from __future__ import annotations

import hashlib

import pytest

from torsionlab.acquisition.channels import CanBus, CanSignal, EncoderChannel, SampledChannel


class TestDeclarations:
    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"fs": 0}, "fs=0 must be a positive finite number"),
            ({"fs": float("nan")}, "fs=nan"),
            ({"name": "a/b"}, "name='a/b'"),
            ({"name": ""}, "name=''"),
            ({"quantity": "speed"}, "quantity='speed' must be one of"),
            ({"dtype": "uint8"}, "dtype='uint8'"),
            ({"sensitivity": float("inf")}, "sensitivity=inf"),
        ],
    )
    def test_sampled_channel(self, kwargs, message):
        args = {"name": "acc", "fs": 1000.0, "unit": "g", **kwargs}
        with pytest.raises(ValueError, match=message):
            SampledChannel(**args)

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"ppr": 0}, "ppr=0 must be a positive integer"),
            ({"ppr": 60.0}, "ppr=60.0"),
            ({"speed_ratio": -1}, "speed_ratio=-1"),
            ({"missing_teeth": (60,)}, "below ppr=60"),
            ({"missing_teeth": (3, 3)}, "distinct"),
            ({"timebase_hz": 0}, "timebase_hz=0"),
            ({"edge": "up"}, "edge='up'"),
            ({"tick_offset": 1.5}, "tick_offset=1.5"),
        ],
    )
    def test_encoder_channel(self, kwargs, message):
        with pytest.raises(ValueError, match=message):
            EncoderChannel(**{"name": "enc", "ppr": 60, **kwargs})

    def test_pulses_per_rev(self):
        assert EncoderChannel(name="w", ppr=60, missing_teeth=(59, 58)).missing_teeth == (58, 59)
        assert EncoderChannel(name="w", ppr=36, missing_teeth=(34, 35)).pulses_per_rev == 34
        assert EncoderChannel(name="w", ppr=60, edge="both").pulses_per_rev == 120

    def test_can_bus(self):
        text = "BO_ 1 X: 8 Y\n"
        bus = CanBus(name="can0", database_text=text)
        assert bus.database_sha256 == hashlib.sha256(text.encode()).hexdigest()
        assert bus.data_width == 8 and CanBus(name="fd", fd=True).data_width == 64
        with pytest.raises(ValueError, match="more than once"):
            CanBus(name="c", signals=(CanSignal(name="A.b"), CanSignal(name="A.b")))
        with pytest.raises(ValueError, match="bitrate=0"):
            CanBus(name="c", bitrate=0)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: EncoderChannel(name="e", ppr=2**20 + 1), "ppr=1048577 must be at most 1048576"),
        (lambda: EncoderChannel(name="e", ppr=10**12), "ppr=1000000000000 must be at most"),
        (lambda: EncoderChannel(name="e", ppr=60, timebase_hz=1e15), "timebase_hz=1e+15"),
        (lambda: EncoderChannel(name="e", ppr=60, speed_ratio=1e-300), "speed_ratio=1e-300"),
        (lambda: EncoderChannel(name="e", ppr=60, speed_ratio=1e4), "speed_ratio=10000.0"),
        (lambda: SampledChannel(name="a", fs=1e15, unit="V"), "fs=1e+15 must be at most 1e+07 Hz"),
        (lambda: SampledChannel(name="a", fs=float("nan"), unit="V"), "fs=nan"),
        (
            lambda: SampledChannel(
                name="a", fs=1e3, unit="m/s^2", quantity="acceleration", radius=1e3
            ),
            "radius=1000 must be at most 10 m",
        ),
        (lambda: CanBus(name="c", bitrate=10**12), "bitrate=1e+12 must be at most 2e+07 bit/s"),
    ],
)
def test_declarations_beyond_the_limits_are_refused(make, message):
    """docs/bench-config.md, "Limits": every declaration, whoever makes it (a bench
    configuration, an import, a run file's reader)."""
    with pytest.raises(ValueError) as info:
        make()
    assert message in str(info.value)


def test_declarations_at_the_limits_are_accepted():
    assert EncoderChannel(name="e", ppr=2**20, timebase_hz=1e10, speed_ratio=1e3).ppr == 2**20
    assert SampledChannel(name="a", fs=1e7, unit="V").fs == 1e7
    assert CanBus(name="c", bitrate=20_000_000).bitrate == 20_000_000
