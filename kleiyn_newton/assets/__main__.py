"""Write the committed USD assets from their specs: ``python -m kleiyn_newton.assets [--check] [--out DIR]``.

Files: kleiyn.usda (the robot), terrain_climb_grid.usdc (the CGCL curriculum), terrain_climb_eval.usdc (the
evaluation chimneys), terrain_walk_grid.usdc (walking levels).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from kleiyn_newton import terrain
from kleiyn_newton.assets.robot import robot_usd_text
from kleiyn_newton.assets.terrain import write_terrain_usd
from kleiyn_newton.paths import CLIMB_EVAL_USD, CLIMB_GRID_USD, ROBOT_USD, USD_DIR, WALK_GRID_USD

TERRAINS = {
    CLIMB_GRID_USD.name: lambda: terrain.chimney_grid(),
    CLIMB_EVAL_USD.name: lambda: terrain.chimney_row(terrain.eval_cells(), "climb_eval"),
    WALK_GRID_USD.name: lambda: terrain.walk_grid(),
}


def generated_assets(names=None) -> dict[str, bytes]:
    """File name -> content of every generated asset (or of those in ``names``)."""
    out = {}
    names = names or [ROBOT_USD.name, *TERRAINS]
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            if name == ROBOT_USD.name:
                out[name] = robot_usd_text().encode()
            else:
                out[name] = write_terrain_usd(TERRAINS[name](), Path(tmp) / name).read_bytes()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m kleiyn_newton.assets", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=USD_DIR, help=f"output directory (default: {USD_DIR})")
    parser.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if a file in --out differs from the generator"
    )
    args = parser.parse_args(argv)
    stale = []
    for name, content in generated_assets().items():
        path = args.out / name
        if args.check:
            if not path.is_file() or path.read_bytes() != content:
                stale.append(path)
            continue
        args.out.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content)
        print(f"wrote {path} ({len(content) / 1024:.0f} KiB)")
    if stale:
        print("stale (rerun `python -m kleiyn_newton.assets`): " + ", ".join(map(str, stale)), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
