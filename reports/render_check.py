"""Render an HTML file in headless Chromium to a PNG, to see what a reader would see.

Used to check that an animation page (``animation.animate_html``) actually
draws, without a display or a GPU: Chromium renders WebGL in software. The
browser gets a throw-away profile, no background services, and a host
resolver that resolves nothing, so a page that needed the network would show
up as missing content rather than quietly fetching it.

Run as a script: ``python -m logbalance.reports.render_check page.html shot.png``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

#: Where Debian's ``chromium`` package installs the browser.
CHROMIUM = "/usr/bin/chromium"


def chromium_path() -> str | None:
    """The Chromium executable, or None when it is not installed."""
    if os.access(CHROMIUM, os.X_OK):
        return CHROMIUM
    return shutil.which("chromium")


def render_html(
    html_path: str | os.PathLike,
    png_path: str | os.PathLike,
    *,
    window_size: tuple[int, int] = (800, 600),
    wait_ms: int = 3000,
    timeout_s: float = 120.0,
) -> Path:
    """Screenshot ``html_path`` in headless Chromium into ``png_path``.

    Parameters
    ----------
    html_path : path-like
        A local HTML file.
    png_path : path-like
        The screenshot to write (PNG, ``window_size`` pixels).
    window_size : (int, int)
        Viewport width and height [px].
    wait_ms : int
        Virtual time [ms] the page runs before the screenshot: Meshcat decodes
        its scene and starts its animation asynchronously after the load event.
    timeout_s : float
        Wall-clock limit [s] for the browser.

    Returns
    -------
    Path
        ``png_path``.

    Raises
    ------
    FileNotFoundError
        If Chromium is not installed, or it wrote no screenshot.
    subprocess.TimeoutExpired
        If the browser runs longer than ``timeout_s``.
    """
    browser = chromium_path()
    if browser is None:
        raise FileNotFoundError(f"{CHROMIUM} not found: apt-get install chromium")
    html = Path(html_path).resolve(strict=True)
    png = Path(png_path).resolve()
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="render_check_") as profile:
        command = [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--host-resolver-rules=MAP * ~NOTFOUND",
            f"--user-data-dir={profile}",
            f"--virtual-time-budget={int(wait_ms)}",
            f"--screenshot={png}",
            f"--window-size={window_size[0]},{window_size[1]}",
            html.as_uri(),
        ]
        result = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s, check=False)
    if not png.exists():
        raise FileNotFoundError(
            f"Chromium wrote no screenshot (exit {result.returncode}): {result.stderr[-2000:]}"
        )
    return png


def main(argv: list[str] | None = None) -> None:
    """Command line ``argv``: render_check HTML PNG."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("html", type=Path)
    parser.add_argument("png", type=Path)
    parser.add_argument("--wait-ms", type=int, default=3000)
    args = parser.parse_args(argv)
    print(render_html(args.html, args.png, wait_ms=args.wait_ms))


if __name__ == "__main__":
    main()
