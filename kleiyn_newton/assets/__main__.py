"""Write the committed USD assets from their specs: ``python -m kleiyn_newton.assets [--check] [--out DIR]``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from kleiyn_newton.assets.robot import robot_usd_text
from kleiyn_newton.paths import ROBOT_USD, USD_DIR


def generated_assets() -> dict[str, str]:
    """File name -> USD text of every generated asset."""
    return {ROBOT_USD.name: robot_usd_text()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m kleiyn_newton.assets", description=__doc__)
    parser.add_argument("--out", type=Path, default=USD_DIR, help=f"output directory (default: {USD_DIR})")
    parser.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if a file in --out differs from the generator"
    )
    args = parser.parse_args(argv)
    stale = []
    for name, text in generated_assets().items():
        path = args.out / name
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(path)
            continue
        args.out.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path} ({len(text) / 1024:.1f} KiB)")
    if stale:
        print("stale (rerun `python -m kleiyn_newton.assets`): " + ", ".join(map(str, stale)), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
