"""The Chaotic-Dwarven-GPT-5 encoder the ONI paper uses (appendix A.1).

Three branches, concatenated, then one fully-connected layer; Sample Factory's GRU core
(``rnn_size``) and linear actor and critic heads follow:
- screen: the 12x12 terminal cells around the cursor as RGB pixels (6x6 px per cell, see
  :mod:`trainer.policy.tiles`) -> Conv 8/4, 4/2, 3/2 (32, 64, 128 maps, ELU);
- message: the 256 message bytes / 255 -> MLP (128, 128), ELU;
- blstats: each of the 27 values times a hand-set scale, clipped to ±5 -> MLP (128, 128), ELU,
  with the scaled vector itself concatenated too;
- concat -> FC 512 (ELU), "a single-layer MLP with 512 hidden units" (paper, appendix A.1).
The paper is silent on the input pipeline, which is the authors' (reference notes §3.1): the
rendered crop, the blstats scales and the extra raw vector; pixels enter unscaled (0-255), as
their runs kept Sample Factory 1's ``obs_scale`` 1. Their code puts its 512-unit layer on the
conv output alone and feeds the 795-wide concatenation to the GRU; the paper's text wins.
"""

import torch
from nle import nethack
from sample_factory.algo.utils.torch_utils import calc_num_elements
from sample_factory.model.encoder import Encoder
from sample_factory.utils.typing import Config, ObsSpace
from torch import Tensor, nn

from oni_core.presets import PRESETS
from trainer.lifetime import die_with_parent_if_worker
from trainer.policy.tiles import NUM_COLORS, TILE, glyph_tiles

# The Chaos-Dwarf baseline's hand-set blstats scales; the fields left out (strength percentage,
# score, depth, monster level, dungeon number and level, condition and alignment flags) are 0.
_SCALES = {
    nethack.NLE_BL_X: 1 / 79,
    nethack.NLE_BL_Y: 1 / 21,
    **{field: 1 / 10 for field in range(nethack.NLE_BL_STR125, nethack.NLE_BL_CHA + 1)},
    nethack.NLE_BL_HP: 1 / 10,
    nethack.NLE_BL_HPMAX: 1 / 10,
    nethack.NLE_BL_GOLD: 1 / 1000,
    nethack.NLE_BL_ENE: 1 / 10,
    nethack.NLE_BL_ENEMAX: 1 / 10,
    nethack.NLE_BL_AC: 1 / 10,
    nethack.NLE_BL_XP: 1 / 10,
    nethack.NLE_BL_EXP: 1 / 100,
    nethack.NLE_BL_TIME: 1 / 1000,
    nethack.NLE_BL_HUNGER: 1.0,
    nethack.NLE_BL_CAP: 1 / 10,
}
BLSTATS_SCALES = tuple(_SCALES.get(field, 0.0) for field in range(nethack.NLE_BLSTATS_SIZE))
BLSTATS_CLIP = 5.0


def crop_around_cursor(grid: Tensor, row: Tensor, col: Tensor, size: int) -> Tensor:
    """``size`` x ``size`` cells of ``grid`` (B, H, W) from (row - size//2, col - size//2);
    cells outside the terminal are 0 (a blank tile)."""
    batch, height, width = grid.shape
    half = size // 2
    padded = nn.functional.pad(grid, (half, half, half, half))
    offsets = torch.arange(size, device=grid.device) - half
    rows = (row.long().clamp(0, height - 1) + half)[:, None] + offsets[None, :]
    cols = (col.long().clamp(0, width - 1) + half)[:, None] + offsets[None, :]
    batch_index = torch.arange(batch, device=grid.device)[:, None, None]
    return padded[batch_index, rows[:, :, None], cols[:, None, :]]


def mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(fan_in, fan_out), nn.ELU()]
    return nn.Sequential(*layers)


class NetHackEncoder(Encoder):
    def __init__(self, cfg: Config, obs_space: ObsSpace) -> None:
        super().__init__(cfg)
        preset = PRESETS[cfg.policy_preset]
        self.crop = preset.crop
        # Buffers move with the module to the learner's device and are not trained.
        self.register_buffer("tiles", torch.from_numpy(glyph_tiles()), persistent=False)
        self.register_buffer("blstats_scales", torch.tensor(BLSTATS_SCALES), persistent=False)
        c1, c2, c3 = preset.conv_channels
        self.conv = nn.Sequential(
            nn.Conv2d(3, c1, kernel_size=8, stride=4),
            nn.ELU(),
            nn.Conv2d(c1, c2, kernel_size=4, stride=2),
            nn.ELU(),
            nn.Conv2d(c2, c3, kernel_size=3, stride=2),
            nn.ELU(),
            nn.Flatten(),
        )
        pixels = self.crop * TILE
        conv_out = calc_num_elements(self.conv, (3, pixels, pixels))
        hidden = preset.branch_hidden
        blstats_size = obs_space["blstats"].shape[0]
        if blstats_size != len(BLSTATS_SCALES):
            raise ValueError(f"blstats has {blstats_size} fields, expected {len(BLSTATS_SCALES)}")
        self.message = mlp([obs_space["message"].shape[0], hidden, hidden])
        self.blstats = mlp([blstats_size, hidden, hidden])
        self.fc = mlp([conv_out + 2 * hidden + blstats_size, preset.out_size])
        self.out_size = preset.out_size

    def render(self, obs: dict[str, Tensor]) -> Tensor:
        """(B, 3, crop*6, crop*6) float pixels of the cells around the cursor."""
        cursor = obs["tty_cursor"]
        row, col = cursor[:, 0], cursor[:, 1]
        chars = crop_around_cursor(obs["tty_chars"].long(), row, col, self.crop)
        colors = crop_around_cursor(obs["tty_colors"].long(), row, col, self.crop) % NUM_COLORS
        # One index_select over the flattened table rather than pairwise (chars, colors) indexing.
        flat = self.tiles.view(-1, 3 * TILE * TILE).index_select(
            0, (chars * NUM_COLORS + colors).view(-1)
        )
        batch, size = chars.shape[0], self.crop * TILE
        cells = flat.view(batch, self.crop, self.crop, 3, TILE, TILE)
        return cells.permute(0, 3, 1, 4, 2, 5).reshape(batch, 3, size, size).float()

    def forward(self, obs: dict[str, Tensor]) -> Tensor:
        blstats = (obs["blstats"].float() * self.blstats_scales).clamp(-BLSTATS_CLIP, BLSTATS_CLIP)
        features = [
            self.conv(self.render(obs)),
            self.message(obs["message"].float() / 255.0),
            self.blstats(blstats),
            blstats,
        ]
        return self.fc(torch.cat(features, dim=1))

    def get_out_size(self) -> int:
        return self.out_size


def make_nethack_encoder(cfg: Config, obs_space: ObsSpace) -> Encoder:
    die_with_parent_if_worker()  # the first ONI code in the learner and inference workers
    return NetHackEncoder(cfg, obs_space)
