"""The CDGPT5 encoder and its small preset: the authors' shapes, the screen pixels, gradients."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from gymnasium import spaces
from nle import nethack

from oni_core.presets import PRESETS
from trainer.policy.cdgpt5 import BLSTATS_SCALES, NetHackEncoder, crop_around_cursor
from trainer.policy.tiles import COLORS, TILE, glyph_tiles

ROWS, COLS = nethack.nethack.TERMINAL_SHAPE
OBS_SPACE = spaces.Dict(
    tty_chars=spaces.Box(0, 255, (ROWS, COLS), np.uint8),
    tty_colors=spaces.Box(0, 15, (ROWS, COLS), np.int8),
    tty_cursor=spaces.Box(0, 255, (2,), np.uint8),
    blstats=spaces.Box(-(2**31), 2**31 - 1, (nethack.NLE_BLSTATS_SIZE,), np.int64),
    message=spaces.Box(0, 255, (256,), np.uint8),
)


def encoder_for(preset: str) -> NetHackEncoder:
    return NetHackEncoder(SimpleNamespace(policy_preset=preset), OBS_SPACE)


def blank_obs(batch: int = 1) -> dict[str, torch.Tensor]:
    return {
        key: torch.zeros((batch, *space.shape), dtype=torch.from_numpy(space.sample()).dtype)
        for key, space in OBS_SPACE.items()
    }


def test_crop_starts_half_a_crop_before_the_cursor_and_pads_with_zero() -> None:
    grid = torch.arange(1, 21).view(1, 4, 5)  # rows 0..3, cols 0..4
    crop = crop_around_cursor(grid, row=torch.tensor([0]), col=torch.tensor([0]), size=3)
    assert crop.tolist() == [[[0, 0, 0], [0, 1, 2], [0, 6, 7]]]
    # An even crop (the paper's 12) puts the cursor at index size // 2, as the authors' renderer.
    crop = crop_around_cursor(grid, row=torch.tensor([2]), col=torch.tensor([2]), size=4)
    assert crop.tolist() == [[[1, 2, 3, 4], [6, 7, 8, 9], [11, 12, 13, 14], [16, 17, 18, 19]]]
    assert crop[0, 2, 2] == grid[0, 2, 2]


def test_tiles_draw_printable_characters_in_their_colour_and_blanks_black() -> None:
    tiles = glyph_tiles()
    assert tiles.shape == (256, 16, 3, TILE, TILE) and tiles.dtype == np.uint8
    assert not tiles[ord(" ")].any() and not tiles[0].any()  # space, unprintable: blank
    red, white = 9, 15
    at = tiles[ord("@"), red].reshape(3, -1)
    assert at[0].max() > 100 and not at[1:].any()  # pure red: no green or blue
    assert tiles[ord("@"), white].sum() > tiles[ord("."), white].sum() > 0  # ink varies
    assert COLORS[white] == (255, 255, 255)


def test_screen_is_the_tiles_of_the_cells_around_the_cursor() -> None:
    encoder = encoder_for("cdgpt5")
    obs = blank_obs()
    obs["tty_cursor"][0] = torch.tensor([10, 40])
    obs["tty_chars"][0, 10, 40] = ord("@")
    obs["tty_colors"][0, 10, 40] = 15
    obs["tty_chars"][0, 9, 41] = ord("d")  # up-right of the hero
    obs["tty_colors"][0, 9, 41] = 1
    screen = encoder.render(obs)
    assert screen.shape == (1, 3, 72, 72)
    tiles = torch.from_numpy(glyph_tiles()).float()
    hero = slice(6 * TILE, 7 * TILE)
    assert torch.equal(screen[0, :, hero, hero], tiles[ord("@"), 15])
    assert torch.equal(screen[0, :, 5 * TILE : 6 * TILE, hero.stop : hero.stop + TILE],
                       tiles[ord("d"), 1])  # fmt: skip
    # Everything else is blank, and pixels are not rescaled (the authors' obs_scale 1).
    assert screen.sum() == tiles[ord("@"), 15].sum() + tiles[ord("d"), 1].sum()
    assert screen.max() > 1


def test_blstats_scales_are_the_baselines() -> None:
    scales = dict(enumerate(BLSTATS_SCALES))
    assert len(scales) == nethack.NLE_BLSTATS_SIZE == 27
    assert scales[nethack.NLE_BL_X] == 1 / 79 and scales[nethack.NLE_BL_Y] == 1 / 21
    assert scales[nethack.NLE_BL_GOLD] == 1 / 1000 and scales[nethack.NLE_BL_HUNGER] == 1
    assert scales[nethack.NLE_BL_XP] == 1 / 10 and scales[nethack.NLE_BL_EXP] == 1 / 100
    assert scales[nethack.NLE_BL_SCORE] == scales[nethack.NLE_BL_DEPTH] == 0
    assert sum(1 for s in BLSTATS_SCALES if s) == 19


def test_cdgpt5_has_the_papers_shape() -> None:
    encoder = encoder_for("cdgpt5")
    convs = [m for m in encoder.conv if isinstance(m, torch.nn.Conv2d)]
    assert [(c.in_channels, c.out_channels, c.kernel_size[0], c.stride[0]) for c in convs] == [
        (3, 32, 8, 4),
        (32, 64, 4, 2),
        (64, 128, 3, 2),
    ]  # the authors' kernels and strides, the paper's 32, 64, 128 maps
    # Conv output 128 x 3 x 3, message 128, blstats 128 + the 27 scaled values -> FC 512.
    (fc,) = [m for m in encoder.fc if isinstance(m, torch.nn.Linear)]
    assert (fc.in_features, fc.out_features) == (1152 + 128 + 128 + 27, 512)
    assert encoder.get_out_size() == 512


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_encoder_output_and_gradients(preset: str) -> None:
    encoder = encoder_for(preset)
    obs = {
        k: torch.from_numpy(np.stack([v.sample() for _ in range(3)])) for k, v in OBS_SPACE.items()
    }
    obs["tty_cursor"] = torch.tensor([[0, 0], [12, 40], [23, 79]], dtype=torch.uint8)
    out = encoder(obs)
    assert out.shape == (3, encoder.get_out_size())
    out.sum().backward()
    assert all(p.grad is not None for p in encoder.parameters())
    # A huge value is clipped (at ±5), not passed on.
    obs["blstats"][:, nethack.NLE_BL_GOLD] = 10**9
    assert torch.isfinite(encoder(obs)).all() and encoder(obs).abs().max() < 100


def test_small_preset_is_much_cheaper() -> None:
    def size(preset: str) -> int:
        return sum(p.numel() for p in encoder_for(preset).parameters())

    assert size("small") * 10 < size("cdgpt5")
