"""The replay opens in a real headless Chromium with no server and shows the scene."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# WebGL on a machine without a GPU: SwiftShader, opted into explicitly (Chromium no
# longer falls back to it silently); the page is a local file we wrote.
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=800,600",
    # At most 5 s of real time for the page. --virtual-time-budget=4000 (virtual time)
    # hung this Chromium (156, Debian 12) in about 1 run of 3, in a CI run twice in a
    # row past 90 s; with --timeout, 0 hangs in 10 runs here, 2.4-3.1 s each.
    "--timeout=5000",
]


def screenshot(html: Path, png: Path, profile: Path, attempts: int = 3) -> None:
    """Screenshots ``html``, retried with a fresh profile (a loaded 2-core machine can
    stall Chromium); a failure says what Chromium printed last."""
    last = ""
    for attempt in range(attempts):
        cmd = [CHROMIUM, *FLAGS, f"--user-data-dir={profile}_{attempt}"]
        cmd += [f"--screenshot={png}", html.resolve().as_uri()]
        try:
            out = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False)
            last = f"exit {out.returncode}: " + " | ".join(out.stderr.strip().splitlines()[-3:])
        except subprocess.TimeoutExpired:
            last = "timed out after 60 s"
            continue
        if png.is_file() and png.stat().st_size > 0:
            return
    pytest.fail(f"chromium wrote no screenshot of {html} in {attempts} attempts ({last})")


@pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium is not installed (Debian: apt-get install chromium; .ci/run does it)",
)
def test_replay_renders_the_scene_in_headless_chromium(recorded_run, tmp_path):
    html = recorded_run / "replay.html"
    text = html.read_text(encoding="utf-8")
    assert "http://" not in text.split("<script>")[0]  # nothing fetched from a server
    png = tmp_path / "replay.png"
    screenshot(html, png, tmp_path / "profile")
    a = (mpimg.imread(png)[:, :, :3] * 255).astype(np.int32)
    assert a.shape[:2] == (600, 800)
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    # Blank would be one colour (or meshcat's sky alone): the ground covers much of it.
    sky = b > r + 30
    ground = (np.abs(a - [0x55, 0x57, 0x5A]).max(-1) < 40) & ~sky
    assert ground.mean() > 0.2 and sky.mean() > 0.05
    # The cones (orange 1.0, 0.33, 0), the planned path (green) and the car are drawn.
    orange = (r > 150) & (g > 30) & (g < 150) & (b < 70) & (r > 2 * g)
    green = (g > 120) & (r < 100) & (b < 100)
    assert orange.sum() >= 15, orange.sum()
    assert green.sum() >= 50, green.sum()
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 300
