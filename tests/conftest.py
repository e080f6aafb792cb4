"""Shared fixtures: the bundled models and the location of ../shared (read, never copied)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

if "DISPLAY" not in os.environ and "WAYLAND_DISPLAY" not in os.environ:
    # as mjgait does, before any test module imports mujoco: offscreen rendering (test_render)
    os.environ.setdefault("MUJOCO_GL", "egl")

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def shared_file(*parts: str) -> Path:
    """A file under ../shared, or skip the test with the reason it is absent."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is absent (the shared material lives beside the repository)")
    return path


@pytest.fixture(scope="session")
def gait():
    from mjgait.model import load_gait

    return load_gait()
