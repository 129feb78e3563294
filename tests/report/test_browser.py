"""The report renders in a real browser: headless Chromium screenshot, which must not be blank."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--force-device-scale-factor=1",
    "--host-resolver-rules=MAP * ~NOTFOUND",
]
WIDTH, HEIGHT = 1280, 2400

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        CHROMIUM is None, reason="chromium is not installed (CI installs it with .ci/browser-setup)"
    ),
]


def screenshot(html_path, tmp_path) -> np.ndarray:
    shot = tmp_path / "shot.png"
    cmd = [
        CHROMIUM,
        *FLAGS,
        f"--user-data-dir={tmp_path / 'profile'}",
        f"--window-size={WIDTH},{HEIGHT}",
        f"--screenshot={shot}",
        html_path.resolve().as_uri(),
    ]
    done = subprocess.run(cmd, capture_output=True, timeout=180, check=False)
    assert shot.is_file(), done.stderr.decode(errors="replace")[-2000:]
    return np.asarray(Image.open(shot).convert("RGB"))


def test_screenshot_is_not_blank(example, tmp_path):
    img = screenshot(example.info.path, tmp_path)
    assert img.shape == (HEIGHT, WIDTH, 3)
    grey = img.mean(axis=2)
    assert (grey < 128).mean() > 0.005  # text and lines
    packed = (
        (img[..., 0].astype(np.uint32) << 16) | (img[..., 1].astype(np.uint32) << 8) | img[..., 2]
    )
    assert np.unique(packed).size > 200  # anti-aliased text and figures
    # the figures were decoded and drawn: the surface's yellow-green (viridis) exists nowhere
    # in the page's own styles
    yellow = (img[..., 0] > 170) & (img[..., 1] > 170) & (img[..., 2] < 100)
    assert yellow.sum() > 300
