"""Write a new robot from a URDF into a config folder, with its tables, a study and a picture.

python -m analysis.new_robot \\
    --urdf package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf \\
    --hand ee_link --table-height 0.0 --id ur5 --out my_study/

Then it runs the science check (`app.preparation.science`, under a minute for the UR5): with
the copied planner and simulated-human parameters, do the simulated people differ, and does
belief beat static and random at the study's T? `--no-science-check` skips it.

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
from app.core.simulated_human.science import ScienceVerdict
from app.preparation.science import check_robot
from app.settings import Settings
from app.study.study_file import load_study_config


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
    parser.add_argument(
        "--no-science-check",
        action="store_true",
        help="skip simulating belief, static and random with the copied parameters",
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        help="planner cache of the science check (default: the server's, so its start reuses "
        "the sequences)",
    )
    parser.add_argument(
        "--jobs", type=int, default=2, help="processes planning the check's sequences (2)"
    )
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
    if not args.no_science_check:
        config = load_study_config(result.study_file)
        verdict, kept = check_robot(
            config,
            args.id,
            config_dir=args.out.resolve(),
            cache_dir=args.cache_dir or Settings().cache_dir,
            jobs=args.jobs,
        )
        for line in science_lines(verdict, kept):
            print(line)
    print("next:")
    print(f"  python -m app --study-config {result.study_file}")
    print("  python -m analysis.bots --url http://127.0.0.1:8000 --n 5")
    return 0


def science_lines(verdict: ScienceVerdict, kept: bool) -> list[str]:
    """The science check's verdict, figures and what to do, as printed."""
    how = "kept from an earlier run" if kept else f"{verdict.seconds:.1f} s"
    lines = [
        f"science check ({how}): {verdict.robot_id}'s simulated people at T = {verdict.T}, "
        "with the copied planner and simulated-human parameters:"
    ]
    lines += [f"  {line}" for line in verdict.table()]
    if verdict.ok:
        lines.append(
            "  passed: the simulated people differ, and belief beats static and random on IoU "
            "and reward by more than the simulation's noise"
        )
        return lines
    lines.append("  WARNING:")
    lines += [f"  - {w}" for w in verdict.warnings()]
    lines.append("  what to do: docs/own-robot.md, 'Does the science carry over to your robot'")
    return lines


if __name__ == "__main__":
    run_cli(lambda: main())
