"""The Chaotic-Dwarven-GPT-5 encoder the ONI paper uses (appendix A.1), written for Sample Factory.

Three branches, concatenated, then one fully-connected layer; Sample Factory's GRU core
(``rnn_size``) and linear actor/critic heads follow:
- map: the top-down view centred on the agent -> 3 conv layers (32, 64, 128 maps, ELU);
- message: the 256 message bytes -> 2-layer MLP (128, 128);
- bottom line (blstats) -> 2-layer MLP (128, 128);
- concat -> FC 512 (ELU).

One departure from the authors' code: they render the crop as RGB pixels (12x12 cells of 6x6 px)
before the convolutions. We embed each cell's character and colour instead, which keeps the same
information and spatial layout without a rendering step in the rollout workers.
"""

import torch
from sample_factory.algo.utils.torch_utils import calc_num_elements
from sample_factory.model.encoder import Encoder
from sample_factory.utils.typing import Config, ObsSpace
from torch import Tensor, nn

from trainer.lifetime import die_with_parent_if_worker
from trainer.policy.presets import PRESETS

# blstats layout (nle.nethack.NLE_BL_X / NLE_BL_Y): the agent's map column and row.
BL_X, BL_Y = 0, 1
NUM_CHARS, NUM_COLORS = 256, 16


def crop_around_agent(grid: Tensor, x: Tensor, y: Tensor, size: int) -> Tensor:
    """Square ``size`` crop of ``grid`` (B, H, W) centred on (x, y); outside the map is 0."""
    batch, height, width = grid.shape
    half = size // 2
    padded = nn.functional.pad(grid, (half, half, half, half))
    offsets = torch.arange(size, device=grid.device) - half
    rows = (y.long().clamp(0, height - 1) + half)[:, None] + offsets[None, :]
    cols = (x.long().clamp(0, width - 1) + half)[:, None] + offsets[None, :]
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
        self.chars = nn.Embedding(NUM_CHARS, preset.cell_embedding)
        self.colors = nn.Embedding(NUM_COLORS, preset.cell_embedding)
        c1, c2, c3 = preset.conv_channels
        self.conv = nn.Sequential(
            nn.Conv2d(2 * preset.cell_embedding, c1, kernel_size=3, padding=1),
            nn.ELU(),
            nn.Conv2d(c1, c2, kernel_size=3, stride=2, padding=1),
            nn.ELU(),
            nn.Conv2d(c2, c3, kernel_size=3, stride=2, padding=1),
            nn.ELU(),
            nn.Flatten(),
        )
        conv_out = calc_num_elements(self.conv, (2 * preset.cell_embedding, self.crop, self.crop))
        hidden = preset.branch_hidden
        self.message = mlp([obs_space["message"].shape[0], hidden, hidden])
        self.blstats = mlp([obs_space["blstats"].shape[0], hidden, hidden])
        self.fc = mlp([conv_out + 2 * hidden, preset.out_size])
        self.out_size = preset.out_size

    def forward(self, obs: dict[str, Tensor]) -> Tensor:
        blstats = obs["blstats"]
        x, y = blstats[:, BL_X], blstats[:, BL_Y]
        chars = crop_around_agent(obs["chars"].long(), x, y, self.crop)
        colors = crop_around_agent(obs["colors"].long(), x, y, self.crop) % NUM_COLORS
        cells = torch.cat([self.chars(chars), self.colors(colors)], dim=-1).permute(0, 3, 1, 2)
        features = [
            self.conv(cells),
            self.message(obs["message"].float() / 255.0),
            # Log-scaling tames blstats' ranges (gold and score reach thousands; flags are 0/1).
            self.blstats(torch.sign(blstats) * torch.log1p(blstats.abs())),
        ]
        return self.fc(torch.cat(features, dim=1))

    def get_out_size(self) -> int:
        return self.out_size


def make_nethack_encoder(cfg: Config, obs_space: ObsSpace) -> Encoder:
    die_with_parent_if_worker()  # the first ONI code in the learner and inference workers
    return NetHackEncoder(cfg, obs_space)
