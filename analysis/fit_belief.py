"""Fit the human-belief models to participants' drawings in the study app's database.

python -m analysis.fit_belief --db DATABASE_URL [--study ID] [--robot ID ...]
                              [--model mrf|bayes|both] [--method pl|grid] [--out FILE] [--json]
                              [--include-pilots] [--include-excluded] [--include-rule-excluded]
                              [--replicates B] [--holdout F] [--seed S]

Reads every drawing (pre-study trials and main-study drawing-mode estimates) with the hand paths
of the demonstrations watched before it, and fits, per robot:

- `mrf`: method §6's simulated human (sigma_N, eta, sigma_d, tau_d, C) by maximum
  pseudo-likelihood (`--method pl`, app/fitting/mrf.py), or by the paper's grid search of the
  same criterion (`--method grid`);
- `bayes`: method §3's gamma by maximum likelihood of the drawn cells, for the accumulating rule
  and the literal product, with the link P(painted) = sigmoid(beta0 + beta1 (b - b_0))
  (app/fitting/bayes.py says why).

The drawings are those of the participants the results count, read through the same data layer
with the same rules as the dashboard and `analysis.report`: completed, live (not pilots or
bots), not excluded by an experimenter nor by the study's exclusion rules; `--include-pilots`,
`--include-excluded` and `--include-rule-excluded` widen it as there. The report
says how many participants and drawings each rule left out.

Each estimate has a 95% bootstrap interval over participants; goodness of fit (log-likelihood
per cell, IoU of predicted vs drawn maps) is scored on held-out participants (`--holdout`,
default a fifth) under models refitted without them, side by side for every model.

Outputs (`--out FILE`, default `fit-output/simulated_human.toml`):
- FILE: the MRF's parameters in `study_config/params/simulated_human.toml`'s schema (robots not
  fitted keep their current values), or, with `--model bayes`, the planner file;
- `remp.toml` beside FILE: `study_config/params/remp.toml` with the fitted gamma (when the
  belief model is fitted; the planner's configured `belief_rule`, accumulate by default);
- `fit_belief.png` (one figure per robot: `fit_belief_<robot>.png`) and `fit_belief.json` (the
  report) beside FILE.
Writing to `study_config/params/simulated_human.toml` updates the simulation and planner in place.

`--json` prints the report as JSON instead of the summary table. Problems with the input (no
such database, no studies, an unknown study, a robot without drawings, a mask that does not fit
the robot's grid) end with one line `error: ...` and exit status 2.
"""

from __future__ import annotations

import os

# One BLAS thread per process, set before numpy loads OpenBLAS (the machine's cores are shared,
# and the fits' small dense steps gain nothing from more).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from analysis._cli import (
    add_config_dir_argument,
    add_inclusion_arguments,
    chosen_config_dir,
    inclusion_from,
    run_cli,
)
from app.core.planning.params import load_planner_params
from app.core.robots.model import load_robot
from app.core.robots.truth import reachability
from app.fitting.figure import draw_fit_figure
from app.fitting.output import write_human_params, write_planner_params
from app.fitting.pipeline import FitOptions, RobotFit, fit_robot
from app.fitting.report import FitReport, LeftOut
from app.fitting.study_drawings import describe, load_drawing_sets

DEFAULT_OUT = Path("fit-output") / "simulated_human.toml"
RULE_NAMES = {
    "not_completed": "did not complete",
    "pilot": "pilots and bots",
    "excluded": "excluded by an experimenter",
}


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(
        prog="python -m analysis.fit_belief", description=(__doc__ or "").split("\n")[0]
    )
    p.add_argument("--db", required=True, help="the study database's URL, e.g. sqlite:///x.db")
    p.add_argument("--study", help="a study's id (default: every study in the database)")
    p.add_argument("--robot", nargs="+", help="robot ids (default: every robot with drawings)")
    p.add_argument("--model", choices=("mrf", "bayes", "both"), default="both")
    p.add_argument("--method", choices=("pl", "grid"), default="pl", help="the MRF's estimator")
    p.add_argument(
        "--combine",
        choices=("nearest", "sum"),
        default="nearest",
        help="how the MRF combines the trajectories seen (method §6; sum: eq. S.1 read literally)",
    )
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the parameter file to write")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_inclusion_arguments(p, "fit")
    p.add_argument("--replicates", type=int, default=1000, help="bootstrap replicates")
    p.add_argument("--holdout", type=float, default=0.2, help="held-out participant fraction")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap and the split")
    p.add_argument("--no-figure", action="store_true", help="skip the figure")
    add_config_dir_argument(p)
    args = p.parse_args(argv)
    if args.replicates < 10:
        p.error("--replicates must be at least 10")
    if not 0 <= args.holdout < 1:
        p.error("--holdout must lie in [0, 1)")
    return args


def _provenance(args: argparse.Namespace, fits: dict[str, RobotFit], who: str) -> str:
    people = ", ".join(
        f"{r}: {f.report.n_participants} participants, {f.report.n_drawings} drawings"
        for r, f in fits.items()
    )
    return f"--db {args.db} --study {args.study or '(all)'} ({who}); {people}"


def _summary(report: FitReport) -> str:
    lines = [f"studies: {', '.join(report.studies)}  ({report.included})"]
    for rule, out in report.left_out.items():
        if out.participants:
            lines.append(
                f"left out ({RULE_NAMES[rule]}): {out.participants} participants, "
                f"{out.drawings} drawings"
            )
    if report.skipped_without_paths:
        lines.append(f"skipped {report.skipped_without_paths} drawings without stored hand paths")
    for r in report.robots:
        lines.append("")
        lines.append(f"{r.robot_id}: {r.n_participants} participants, {r.n_drawings} drawings")
        if r.mrf is not None:
            lines.append(f"  MRF ({r.mrf.method}), log PL/cell {r.mrf.mean_pl:.4f}:")
            for name, e in r.mrf.params.items():
                lines.append(
                    f"    {name:8s} {e.estimate:10.4g}   95% CI [{e.ci_low:.4g}, {e.ci_high:.4g}]"
                )
        for b in r.bayes:
            lines.append(
                f"  belief ({b.rule}), log-lik/cell {b.mean_ll:.4f}: gamma {b.gamma.estimate:.4g} "
                f"[{b.gamma.ci_low:.4g}, {b.gamma.ci_high:.4g}] /cell², link beta0 "
                f"{b.beta0.estimate:.3g}, beta1 {b.beta1.estimate:.3g}"
            )
        if r.heldout:
            lines.append(f"  held out ({r.heldout_participants} participants):")
            lines.append(f"    {'model':22s} {'loglik/cell':>12s} {'IoU':>7s} {'PL/cell':>9s}")
            for h in r.heldout:
                pl = f"{h.pl_per_cell:.4f}" if h.pl_per_cell is not None else "-"
                lines.append(f"    {h.model:22s} {h.loglik_per_cell:12.4f} {h.iou:7.3f} {pl:>9s}")
    lines.append("")
    lines += [f"{k}: {v}" for k, v in report.outputs.items()]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the fit; return the exit status."""
    args = parse_args(argv)
    inclusion = inclusion_from(args)
    folder = chosen_config_dir(args)
    sets, loaded = load_drawing_sets(
        args.db, study=args.study, robots=args.robot, inclusion=inclusion, config_dir=folder
    )
    options = FitOptions(
        model=args.model,
        method=args.method,
        combine=args.combine,
        replicates=args.replicates,
        holdout=args.holdout,
        seed=args.seed,
    )
    fits: dict[str, RobotFit] = {}
    for rid, drawings in sets.items():
        with tqdm(desc=f"{rid}: fitting", unit="step", disable=args.json, file=sys.stderr) as bar:

            def step(what: str, bar: tqdm = bar) -> None:
                bar.set_postfix_str(what, refresh=False)
                bar.update(1)

            fits[rid] = fit_robot(drawings, options, step)
    out: Path = args.out
    outputs: dict[str, str] = {}
    provenance = _provenance(args, fits, describe(inclusion))
    mrf_params = {r: f.mrf.params for r, f in fits.items() if f.mrf is not None}
    gammas = {}
    for r, f in fits.items():
        planner_rule = None
        if f.bayes:
            robot_file = load_robot(r, folder).config
            planner_file = robot_file.resolve(robot_file.planner_params)
            planner_rule = load_planner_params(r, planner_file).belief_rule
        for b in f.bayes:
            if b.rule == planner_rule:
                gammas[r] = b.gamma
    if mrf_params:
        write_human_params(out, mrf_params, provenance=provenance)
        outputs["simulated_human"] = str(out)
    if gammas:
        planner = out if not mrf_params else out.parent / "remp.toml"
        write_planner_params(planner, gammas, provenance=provenance)
        outputs["planner"] = str(planner)
    if not args.no_figure:
        for r, f in fits.items():
            fig = out.parent / (f"fit_belief_{r}.png" if len(fits) > 1 else "fit_belief.png")
            draw_fit_figure(
                fig,
                sets[r],
                reachability(load_robot(r, folder)).reachable,
                mrf=f.mrf.params if f.mrf else None,
                bayes=f.bayes,
                rng=np.random.default_rng(args.seed),
                title=f"{r}: drawings and fitted models ({f.report.n_participants} participants)",
            )
            outputs[f"figure {r}"] = str(fig)
    report = FitReport(
        database=args.db,
        studies=loaded.studies,
        include_pilots=inclusion.include_pilots,
        include_excluded=inclusion.include_excluded,
        include_rule_excluded=inclusion.include_rule_excluded,
        included=describe(inclusion),
        left_out={
            rule: LeftOut(participants=n, drawings=k) for rule, (n, k) in loaded.left_out.items()
        },
        skipped_without_paths=loaded.skipped_without_paths,
        robots=[f.report for f in fits.values()],
        outputs=outputs,
    )
    report_path = out.parent / "fit_belief.json"
    outputs["report"] = str(report_path)
    report = report.model_copy(update={"outputs": outputs})
    report_path.write_text(report.model_dump_json(indent=2))
    if args.json:
        print(report.model_dump_json(indent=2))
    else:
        print(_summary(report))
    return 0


if __name__ == "__main__":
    run_cli(main)
