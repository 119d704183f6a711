"""The CDGPT5 encoder and its small preset: shapes, the agent-centred crop, gradients."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from gymnasium import spaces

from trainer.policy.cdgpt5 import NetHackEncoder, crop_around_agent
from trainer.policy.presets import PRESETS

OBS_SPACE = spaces.Dict(
    chars=spaces.Box(0, 255, (21, 79), np.uint8),
    colors=spaces.Box(0, 15, (21, 79), np.uint8),
    blstats=spaces.Box(-(2**31), 2**31 - 1, (27,), np.int64),
    message=spaces.Box(0, 255, (256,), np.uint8),
)


def test_crop_is_centred_on_the_agent_and_zero_padded() -> None:
    grid = torch.arange(1, 21).view(1, 4, 5)  # rows 0..3, cols 0..4
    crop = crop_around_agent(grid, x=torch.tensor([0]), y=torch.tensor([0]), size=3)
    assert crop.tolist() == [[[0, 0, 0], [0, 1, 2], [0, 6, 7]]]
    crop = crop_around_agent(grid, x=torch.tensor([2]), y=torch.tensor([2]), size=3)
    assert crop.tolist() == [[[7, 8, 9], [12, 13, 14], [17, 18, 19]]]


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_encoder_output_and_gradients(preset: str) -> None:
    encoder = NetHackEncoder(SimpleNamespace(policy_preset=preset), OBS_SPACE)
    obs = {
        k: torch.from_numpy(np.stack([v.sample() for _ in range(3)])) for k, v in OBS_SPACE.items()
    }
    obs["blstats"][:, 0] = torch.tensor([0, 40, 78])
    obs["blstats"][:, 1] = torch.tensor([0, 10, 20])
    out = encoder(obs)
    assert out.shape == (3, PRESETS[preset].out_size) == (3, encoder.get_out_size())
    out.sum().backward()
    assert all(p.grad is not None for p in encoder.parameters())


def test_small_preset_is_much_cheaper() -> None:
    def size(preset: str) -> int:
        encoder = NetHackEncoder(SimpleNamespace(policy_preset=preset), OBS_SPACE)
        return sum(p.numel() for p in encoder.parameters())

    assert size("small") * 10 < size("cdgpt5")
