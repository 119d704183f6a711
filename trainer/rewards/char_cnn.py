"""The reward model of ONI-classification and ONI-ranking (paper, appendix "Our reward model").

    x = latin-1 bytes of the caption, zero-padded / truncated to 256
    h = Embedding(256, 32)(x)                                    length 256
    h = MaxPool(3, 3)(ReLU(Conv1d(64, k=7)(h)))                  250 -> 83
    h = MaxPool(3, 3)(ReLU(Conv1d(64, k=7)(h)))                  77  -> 25
    h = ReLU(Conv1d(64, k=3)(h)), twice                          23, 21
    h = MaxPool(3, 3)(ReLU(Conv1d(64, k=3)(h)))                  19  -> 6
    f(c) = Linear(1)(MLP 384 -> 128 -> 256 -> 512, ReLU)(flatten(h))

The paper fixes five conv layers of 64 maps with pooling after layers 1, 2 and 5, and the MLP; the
kernel sizes and the 32-d byte embedding are those of NLE's message encoder (the reference code's
``lt_cnn``), which the paper cites. The scalar f(c) is a logit for classification and a
Bradley-Terry score for ranking.
"""

import torch
from torch import nn

from trainer.rewards.composite import MESSAGE_BYTES

EMBEDDING_DIM = 32
FEATURE_MAPS = 64


def encode_captions(captions: list[str]) -> torch.Tensor:
    """(N, 256) uint8 bytes of the captions: latin-1, zero-padded, truncated to 256."""
    if not captions:
        return torch.zeros((0, MESSAGE_BYTES), dtype=torch.uint8)
    # Captions are latin-1 decodes of NLE bytes, so "replace" only matters for hand-typed text.
    raw = bytearray().join(
        c.encode("latin-1", errors="replace")[:MESSAGE_BYTES].ljust(MESSAGE_BYTES, b"\0")
        for c in captions
    )
    return torch.frombuffer(raw, dtype=torch.uint8).reshape(len(captions), MESSAGE_BYTES)


def _conv(in_maps: int, kernel: int, pool: bool) -> list[nn.Module]:
    layers: list[nn.Module] = [nn.Conv1d(in_maps, FEATURE_MAPS, kernel), nn.ReLU()]
    return [*layers, nn.MaxPool1d(3, 3)] if pool else layers


class CharCNN(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        # Byte 0 is the padding, so it embeds to zeros.
        self.embedding = nn.Embedding(256, EMBEDDING_DIM, padding_idx=0)
        self.conv = nn.Sequential(
            *_conv(EMBEDDING_DIM, 7, pool=True),
            *_conv(FEATURE_MAPS, 7, pool=True),
            *_conv(FEATURE_MAPS, 3, pool=False),
            *_conv(FEATURE_MAPS, 3, pool=False),
            *_conv(FEATURE_MAPS, 3, pool=True),
        )
        self.head = nn.Sequential(
            nn.Flatten(),
            nn.Linear(FEATURE_MAPS * 6, 128),
            nn.ReLU(),
            nn.Linear(128, 256),
            nn.ReLU(),
            nn.Linear(256, 512),
            nn.ReLU(),
            nn.Linear(512, 1),
        )

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """(N, 256) bytes -> (N, 64, 6) conv features, computed over the captions' bytes only.

        Padding embeds to one vector, so wherever a layer's window holds only padding its output
        is a per-map constant (the "tail"); most of a caption's 256 bytes are padding (NetHack's
        messages are ~30-80 bytes), and convolving them was half of all multiply-adds. Each layer
        runs on the positions that see a caption byte (the "live" prefix) with the tail's value
        appended where a window needs it; the result equals the full-width stack's. The tail
        rides along as one extra all-padding row, whose every position holds it.

        One caption goes through the full-width stack instead: PyTorch convolves a batch of one
        with its own kernels and larger ones with oneDNN, which costs more on tiny inputs (one
        caption, timed beside a learning run: 0.70 ms full width, 1.38 ms trimmed as two rows;
        from ~5 captions on trimming wins, bench/char_cnn.py)."""
        if len(x) == 1:
            return self.full_width_features(x)
        nonzero = (x != 0).any(0).nonzero()
        live = int(nonzero[-1]) + 1 if len(nonzero) else 1  # at least one position to run on
        rows = torch.cat([x[:, :live], x.new_zeros((1, live))])
        h = self.embedding(rows.long()).transpose(1, 2)
        width = x.shape[1]  # the full-width stack's length at this layer's input
        for layer in self.conv:
            if isinstance(layer, nn.Conv1d):  # an output sees k positions: k - 1 tail ones
                k = layer.kernel_size[0]
                needed, out_width = h.shape[2] + k - 1, width - k + 1
            elif isinstance(layer, nn.MaxPool1d):  # kernel = stride, one int (_conv)
                assert isinstance(layer.kernel_size, int)
                k = layer.kernel_size  # fill the last window that holds a live position
                out_width = width // k
                needed = min(-(-h.shape[2] // k), out_width) * k
            else:
                h = layer(h)
                continue
            needed = min(needed, width)
            tail = h[-1:, :, :1].expand(len(h), -1, max(needed - h.shape[2], 0))
            h = layer(torch.cat([h, tail], 2)[:, :, :needed])
            width = out_width
        h, tail = h[:-1], h[-1:, :, :1]
        return torch.cat([h, tail.expand(len(h), -1, width - h.shape[2])], 2)

    def full_width_features(self, x: torch.Tensor) -> torch.Tensor:
        """The plain stack over all 256 bytes: what features() must equal (its test compares
        the two, bench/char_cnn.py times them)."""
        return self.conv(self.embedding(x.long()).transpose(1, 2))

    def head_scores(self, features: torch.Tensor) -> torch.Tensor:
        """(N, 64, 6) conv features -> (N,) scores f(c)."""
        return self.head(features).squeeze(1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, 256) bytes -> (N,) scores f(c)."""
        return self.head_scores(self.features(x))
