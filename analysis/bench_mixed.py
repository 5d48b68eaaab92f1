"""What the "all robots" mixed model costs, beside statsmodels' MixedLM on the same data.

    python -m analysis.bench_mixed [--n 50 101 202 303] [--repeats 5] [--seed 0]

For each N, simulates a study of N people x 3 robots, each robot under another condition (a
Latin square, people differing as much as their residual), and fits `value ~ condition + robot
+ (1 | participant)` twice per repeat (with and without the condition, as the likelihood-ratio
test does) by `app.results.mixed` and by statsmodels' MixedLM (the fit the dashboard used before:
BFGS, then L-BFGS and CG). Prints the seconds per pair of fits of each, their ratio, and the
largest difference of the log-likelihoods and of the fixed effects. statsmodels comes with the
test dependencies (`pip install -e '.[test]'`).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import numpy.typing as npt

from analysis._cli import run_cli
from app.results.mixed import _fit

FloatArray = npt.NDArray[np.float64]


def _study(
    rng: np.random.Generator, n: int
) -> tuple[FloatArray, FloatArray, FloatArray, list[str]]:
    """(y, full design, reduced design, groups) of n people x 3 robots."""
    person = np.repeat(np.arange(n), 3)
    robot = np.tile(np.arange(3), n)
    condition = (person + robot) % 3
    y = (
        rng.normal(0, 0.5, n)[person]
        + 0.2 * robot
        + 0.1 * (condition == 0)
        + rng.normal(0, 0.5, 3 * n)
    )
    ones = np.ones(3 * n)
    robots = [robot == k for k in (1, 2)]
    full = np.column_stack([ones, condition == 1, condition == 2, *robots]).astype(np.float64)
    reduced = np.column_stack([ones, *robots]).astype(np.float64)
    return y, full, reduced, [f"p{i}" for i in person]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m analysis.bench_mixed", description=__doc__)
    parser.add_argument("--n", type=int, nargs="+", default=[50, 101, 202, 303], help="people")
    parser.add_argument("--repeats", type=int, default=5, help="studies per N")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if min(args.n) < 3 or args.repeats < 1:
        parser.error("--n needs at least 3 people and --repeats at least 1")
    try:
        from statsmodels.regression.mixed_linear_model import MixedLM
    except ImportError:
        parser.error("statsmodels is not installed: pip install -e '.[test]'")
    rng = np.random.default_rng(args.seed)
    print("N  ours (s/pair)  statsmodels (s/pair)  ratio  max |d llf|  max |d beta|")
    for n in args.n:
        ours = theirs = 0.0
        d_llf = d_beta = 0.0
        for _ in range(args.repeats):
            y, full, reduced, groups = _study(rng, n)
            t = time.perf_counter()
            fits = [_fit(y, x, groups) for x in (full, reduced)]
            ours += time.perf_counter() - t
            t = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                refs = [
                    MixedLM(y, x, groups=np.asarray(groups)).fit(
                        reml=False, method=["bfgs", "lbfgs", "cg"]
                    )
                    for x in (full, reduced)
                ]
            theirs += time.perf_counter() - t
            for a, b in zip(fits, refs, strict=True):
                d_llf = max(d_llf, abs(a.llf - float(b.llf)))
                d_beta = max(d_beta, float(np.abs(a.fe_params - np.asarray(b.fe_params)).max()))
        ours, theirs = ours / args.repeats, theirs / args.repeats
        print(f"{n:<3}  {ours:.4f}  {theirs:.3f}  {theirs / ours:.0f}x  {d_llf:.1e}  {d_beta:.1e}")
    return 0


if __name__ == "__main__":
    run_cli(main)
