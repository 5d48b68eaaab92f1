"""Write a new robot from a URDF into a config folder, with its tables, a study and a picture.

python -m analysis.new_robot \\
    --urdf package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf \\
    --hand ee_link --table-height 0.0 --id ur5 --out my_study/

Then look at my_study/ur5_workspace.png and start the study:
python -m app --study-config my_study/study.toml (docs/own-robot.md).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from analysis._cli import run_cli
from analysis.workspace import write_picture
from app.core.robots.model import load_robot
from app.core.robots.robot_file import DEFAULT_CONFIG_DIR
from app.core.robots.scaffold import ScaffoldRequest, scaffold_robot


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m analysis.new_robot", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--urdf", required=True, help="URDF file, or package://NAME/... in an installed package"
    )
    parser.add_argument("--hand", required=True, help="the URDF link that is the hand")
    parser.add_argument("--id", required=True, help="the robot's id, e.g. ur5")
    parser.add_argument("--out", type=Path, required=True, help="the config folder to write")
    parser.add_argument(
        "--table-height",
        type=float,
        help="height of the table top in the URDF root frame (m, z up); required",
    )
    parser.add_argument(
        "--plane",
        type=float,
        nargs=9,
        metavar=("OX", "OY", "OZ", "UX", "UY", "UZ", "VX", "VY", "VZ"),
        help="instead of --table-height: the study plane's origin, x axis and y axis in the "
        "URDF root frame (a planar arm's own plane)",
    )
    parser.add_argument(
        "--hover-height", type=float, default=0.10, help="hand above the table (m, default 0.10)"
    )
    parser.add_argument("--name", help="the name participants see (default: the id)")
    parser.add_argument("--cell-size", type=float, help="grid cell side (m; default: chosen)")
    parser.add_argument(
        "--source-config-dir",
        type=Path,
        default=DEFAULT_CONFIG_DIR,
        help="the config folder whose study and parameter tables are copied",
    )
    parser.add_argument("--study", type=Path, help="the study file to copy (default: its study)")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    result = scaffold_robot(
        ScaffoldRequest(
            urdf=args.urdf,
            hand=args.hand,
            robot_id=args.id,
            out_dir=args.out,
            table_height=args.table_height,
            hover_height=args.hover_height,
            plane=tuple(args.plane) if args.plane else None,
            name=args.name,
            cell_size=args.cell_size,
            source_dir=args.source_config_dir,
            study=args.study,
        )
    )
    scaffolded = time.perf_counter()
    picture = args.out / f"{args.id}_workspace.png"
    write_picture(load_robot(args.id, args.out.resolve()), picture)
    drawn = time.perf_counter()
    print(
        f"wrote {result.robot_file}, {args.out / 'params'}/*.toml [{args.id}], "
        f"{result.study_file} ({scaffolded - started:.1f} s)"
    )
    print(f"wrote {picture} ({drawn - scaffolded:.1f} s)")
    print("chose:")
    for line in result.choices:
        print(f"  {line}")
    print("check:")
    for line in result.checks:
        print(f"  {line}")
    print("next:")
    print(f"  python -m app --study-config {result.study_file}")
    print("  python -m analysis.bots --url http://127.0.0.1:8000 --n 5")
    return 0


if __name__ == "__main__":
    run_cli(lambda: main())
