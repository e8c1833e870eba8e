"""Tasks by name: ``make_config("climb")``, ``make_config("walk")``."""

from __future__ import annotations

from kleiyn_newton.tasks.climb import ClimbConfig
from kleiyn_newton.tasks.config import EnvConfig
from kleiyn_newton.tasks.walk import WalkConfig

TASKS: dict[str, type[EnvConfig]] = {"climb": ClimbConfig, "walk": WalkConfig}


def make_config(task: str, **overrides) -> EnvConfig:
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r} (choose from: {', '.join(TASKS)})")
    return TASKS[task](**overrides)
