"""Where the repository keeps its committed artefacts."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
USD_DIR = REPO_ROOT / "assets" / "usd"
ROBOT_USD = USD_DIR / "kleiyn.usda"
CLIMB_GRID_USD = USD_DIR / "terrain_climb_grid.usdc"
CLIMB_EVAL_USD = USD_DIR / "terrain_climb_eval.usdc"
WALK_GRID_USD = USD_DIR / "terrain_walk_grid.usdc"
# The committed terrains by the names configs and command lines use.
TERRAINS = {"climb_grid": CLIMB_GRID_USD, "climb_eval": CLIMB_EVAL_USD, "walk_grid": WALK_GRID_USD}
# A run directory's resolved configuration, written by train.py (training.save_config).
RUN_CONFIG_FILE = "config.json"
