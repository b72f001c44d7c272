"""pilotid.agents: pilots that fly the landing approach, and their rollouts.

A pilot is anything with stable-baselines3's ``predict`` contract
(:class:`~pilotid.agents.base.Pilot`).  Scripted pilots (:mod:`~pilotid.agents.multiloop`)
have exactly known describing functions, and so do the precision-model pilots of the
tracking task (:mod:`~pilotid.agents.precision`); trained RL pilots
(:mod:`~pilotid.agents.rl.pilot`, needs the ``rl`` extra) get theirs by linearizing the
policy.  :func:`~pilotid.experiments.rollout.simulate` turns any pilot's approach into records
with ground truth.  The RL names are imported on first use, so that scripted pilots and
rollouts work without torch.
"""

from __future__ import annotations

import importlib
from typing import Any

from pilotid.agents.base import Pilot
from pilotid.agents.closed_loop import ClosedLoopStats, calibrate_remnant, closed_loop_stats
from pilotid.agents.multiloop import (
    GustFeedforwardPilot,
    MultiloopPilot,
    MultiloopPilotParams,
    PilotARXRows,
)
from pilotid.agents.precision import PrecisionPilot, PrecisionPilotParams
from pilotid.agents.registry import SCRIPTED_PILOTS, make_pilot

_LAZY = {
    "RLPilot": "pilotid.agents.rl.pilot",
    "load_rl_pilot": "pilotid.agents.rl.pilot",
    "HumanInterface": "pilotid.agents.rl.interface",
    "InterfaceConfig": "pilotid.agents.rl.interface",
    "linearize_policy": "pilotid.agents.rl.linearize",
    "TrainingSettings": "pilotid.agents.rl.training",
    "train": "pilotid.agents.rl.training",
}

__all__ = [
    "SCRIPTED_PILOTS",
    "ClosedLoopStats",
    "GustFeedforwardPilot",
    "MultiloopPilot",
    "MultiloopPilotParams",
    "Pilot",
    "PilotARXRows",
    "PrecisionPilot",
    "PrecisionPilotParams",
    "calibrate_remnant",
    "closed_loop_stats",
    "make_pilot",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'pilotid.agents' has no attribute {name!r}")
