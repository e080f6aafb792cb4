"""Screenshot a Rerun recording in the real viewer, under a virtual display.

    python scripts/screenshot_rerun.py FILE.rrd OUT.png [--size 1600x1000]

Needs ``xvfb-run`` and a software renderer (Debian: ``apt-get install -y xvfb
mesa-vulkan-drivers``); the viewer is the rerun-sdk's bundled ``rerun``.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path


def screenshot(recording: Path, out: Path, size: str = "1600x1000", timeout: float = 180.0) -> Path:
    """Render ``recording`` in the viewer and save what it shows to ``out`` (PNG)."""
    xvfb, rerun = shutil.which("xvfb-run"), shutil.which("rerun")
    if xvfb is None or rerun is None:
        raise SystemExit("needs xvfb-run and rerun: apt-get install -y xvfb mesa-vulkan-drivers; pip install rerun-sdk")
    if not recording.is_file():
        raise SystemExit(f"no recording at {recording}")
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [xvfb, "-a", "-s", f"-screen 0 {size}x24", rerun, str(recording), "--screenshot-to", str(out),
           "--window-size", size]
    subprocess.run(cmd, check=True, timeout=timeout, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    if not out.is_file():
        raise SystemExit(f"the viewer wrote no screenshot to {out}")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("recording", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--size", default="1600x1000")
    args = p.parse_args(argv)
    print(f"wrote {screenshot(args.recording, args.out, args.size)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
