"""From a camera frame to the Braitenberg inputs (docs/braitenberg.md): red mask and red / non-red
fractions.

Red: hue within ``HUE_TOLERANCE`` of 0°, saturation and value at least 30/255.
``red_left`` / ``red_right``: the red fraction of each half of the image (the reference circuit's "half's
red fraction of the whole image x 2"); ``non_red``: the fraction of the image that is not red.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phasmid.shared.schema import messages as m

MIN_SATURATION = 30 / 255  # the reference circuit's thresholds
MIN_VALUE = 30 / 255
HUE_TOLERANCE = 20.0  # degrees either side of 0: the red cylinder under our lights sits at 0 ± 3


@dataclass(frozen=True)
class Fractions:
    red_left: float
    red_right: float
    non_red: float


def frame_problem(img: m.CameraImage) -> str:
    """Why a validated frame still cannot be used ("" if it can): its size must add up."""
    if img.step != 3 * img.width:
        return f"step {img.step} does not match width {img.width} x 3 bytes (rgb8)"
    if len(img.data) != img.height * img.step:
        return f"{len(img.data)} bytes of data for {img.width}x{img.height} rgb8 ({img.height * img.step} expected)"
    return ""


def red_mask(rgb: np.ndarray) -> np.ndarray:
    """Boolean (H, W) mask of red pixels of an (H, W, 3) uint8 image."""
    x = rgb.astype(np.float32) / 255.0
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    mx = x.max(axis=-1)
    mn = x.min(axis=-1)
    chroma = mx - mn
    sat = np.where(mx > 0, chroma / np.maximum(mx, 1e-9), 0.0)
    # hue of pixels whose maximum is red: 60 * (g - b) / chroma, in (-60, 60) degrees
    hue = 60.0 * (g - b) / np.maximum(chroma, 1e-9)
    return (mx == r) & (chroma > 0) & (np.abs(hue) <= HUE_TOLERANCE) & (sat >= MIN_SATURATION) & (mx >= MIN_VALUE)


def fractions(img: m.CameraImage) -> Fractions:
    """Red fraction of the left and right halves and the non-red fraction of a frame."""
    rgb = np.frombuffer(img.data, dtype=np.uint8).reshape(img.height, img.width, 3)
    mask = red_mask(rgb)
    half = img.width // 2
    left, right = mask[:, :half], mask[:, img.width - half:]
    return Fractions(red_left=float(left.mean()), red_right=float(right.mean()), non_red=float(1.0 - mask.mean()))
