"""Pixel tiles of every terminal character in every colour: what CDGPT5's image branch sees.

The authors' env (reference notes §1.2, §3.1) renders the 12x12 terminal cells around the hero as
RGB pixels before the policy's convolutions: each character drawn at font size 9, centred in the
box that fits every character, area-resized to 6x6 px, in one of NetHack's 16 terminal colours.
:func:`glyph_tiles` draws that table once; the encoder indexes it with ``tty_chars`` and
``tty_colors``, which gives the same pixels as rendering in the rollout workers without moving
15 KB images through Sample Factory's buffers.

Their font is Hack; the nearest one a registry package ships is DejaVu Sans Mono (Hack is a
fork of it, with the same metrics), which matplotlib carries.
"""

from functools import cache
from pathlib import Path

import matplotlib
import numpy as np
from PIL import Image, ImageDraw, ImageFont

FONT_PATH = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSansMono.ttf"
FONT_SIZE = 9
TILE = 6  # px per cell side after resizing
NUM_CHARS, NUM_COLORS = 256, 16

# NetHack's 16 terminal colours (CLR_BLACK .. CLR_WHITE) as the authors' renderer paints them,
# the two greys swapped from the usual terminal palette: CLR_GRAY (7, most of the map) is the
# darker #808080, NO_COLOR (8) the lighter #C0C0C0.
COLORS: tuple[tuple[int, int, int], ...] = (
    (0x00, 0x00, 0x00),
    (0x80, 0x00, 0x00),
    (0x00, 0x80, 0x00),
    (0x80, 0x80, 0x00),
    (0x00, 0x00, 0x80),
    (0x80, 0x00, 0x80),
    (0x00, 0x80, 0x80),
    (0x80, 0x80, 0x80),
    (0xC0, 0xC0, 0xC0),
    (0xFF, 0x00, 0x00),
    (0x00, 0xFF, 0x00),
    (0xFF, 0xFF, 0x00),
    (0x00, 0x00, 0xFF),
    (0xFF, 0x00, 0xFF),
    (0x00, 0xFF, 0xFF),
    (0xFF, 0xFF, 0xFF),
)


@cache
def glyph_tiles() -> np.ndarray:
    """uint8 (256 chars, 16 colours, 3, TILE, TILE); unprintable characters are blank."""
    font = ImageFont.truetype(str(FONT_PATH), FONT_SIZE)
    text = [chr(i) if chr(i).isprintable() else " " for i in range(NUM_CHARS)]
    boxes = np.array([font.getbbox(ch) for ch in text])
    width, height = int(boxes[:, 2].max()), int(boxes[:, 3].max())
    ink = np.zeros((NUM_CHARS, TILE, TILE), np.float32)  # coverage in [0, 1] after resizing
    for index, ch in enumerate(text):
        image = Image.new("L", (width, height))
        _, _, right, bottom = font.getbbox(ch)
        ImageDraw.Draw(image).text(
            ((width - right) // 2, (height - bottom) // 2), ch, font=font, fill=255
        )
        # BOX is area averaging, as the authors' cv2 INTER_AREA.
        ink[index] = np.asarray(image.resize((TILE, TILE), Image.Resampling.BOX)) / 255.0
    # Text drawn in a colour on black is that colour times the coverage; tinting one white
    # drawing per character gives the authors' per-colour drawings up to rounding, 16x faster.
    rgb = np.array(COLORS, np.float32)  # (16, 3)
    tiles = ink[:, None, None] * rgb[None, :, :, None, None]
    return np.rint(tiles).astype(np.uint8)
