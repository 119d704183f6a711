"""Network sizes per preset, as data: the CLI lists them and the backend validates a launch's
preset without loading torch; the encoder (trainer/policy/cdgpt5.py) builds from them."""

from dataclasses import dataclass


@dataclass(frozen=True)
class EncoderPreset:
    crop: int  # side of the square terminal crop around the hero, in cells (6x6 px each)
    conv_channels: tuple[int, int, int]
    branch_hidden: int  # message and blstats MLP widths
    out_size: int  # the FC layer over all branches, before the GRU


PRESETS = {
    "cdgpt5": EncoderPreset(crop=12, conv_channels=(32, 64, 128), branch_hidden=128, out_size=512),
    # For CPU tests and the demo: the same network, a fraction of the arithmetic.
    "small": EncoderPreset(crop=9, conv_channels=(8, 16, 16), branch_hidden=32, out_size=64),
}
# The GRU width Sample Factory builds after the encoder, per preset (cfg.rnn_size).
RNN_SIZES = {"cdgpt5": 512, "small": 64}
