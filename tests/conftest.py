"""Shared helpers: the shipped configs and a builder for arms written inline as YAML."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

import robokin

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
SHIPPED = sorted(CONFIGS.glob("*.yaml"))


def arm_from_yaml(text: str) -> robokin.Arm:
    """An :class:`robokin.Arm` from inline YAML (dedented)."""
    return robokin.Arm(robokin.parse_arm_text(textwrap.dedent(text), "<test>"))


def random_q(arm: robokin.Arm, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
    """Uniform joint values inside the limits (shrunk by ``margin`` of the range on each side)."""
    span = arm.upper - arm.lower
    return arm.lower + span * (margin + (1 - 2 * margin) * rng.random(arm.dof))


@pytest.fixture(params=[p.stem for p in SHIPPED])
def shipped_arm(request: pytest.FixtureRequest) -> robokin.Arm:
    return robokin.load_arm(CONFIGS / f"{request.param}.yaml")
