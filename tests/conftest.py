"""Shared fixtures: the bundled models and the location of ../shared (read, never copied)."""

from __future__ import annotations

from pathlib import Path

import pytest

import mjgait  # noqa: E402,F401  - sets MUJOCO_GL (headless, EGL present) before any test imports mujoco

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
