"""``scdata compare RESULTS_A RESULTS_B --out DIR``: paired differences of two score runs."""

from __future__ import annotations

import argparse
from typing import Any

from scdata.cli.common import die


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "compare",
        help="paired comparison of two score folders (bootstrap CI, Wilcoxon signed-rank)",
        description=(
            "Pair the samples two `scdata score` runs have in common and report, per split, the "
            "mean difference A - B with a bootstrap CI and a Wilcoxon signed-rank p-value: "
            "compare.md, compare.json and PNG plots in --out."
        ),
    )
    p.add_argument("results_a", help="score folder (or scores.csv) of A")
    p.add_argument("results_b", help="score folder (or scores.csv) of B")
    p.add_argument(
        "--metric",
        action="append",
        default=None,
        help="metric to compare (repeatable; default: surface/filled Jaccard, chamfer_l1, fscore@0.01)",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from scdata.metrics.compare import compare_results

    try:
        res = compare_results(
            args.results_a,
            args.results_b,
            args.out,
            metrics=args.metric,
            n_boot=args.n_boot,
            seed=args.seed,
            plots=not args.no_plots,
        )
    except ValueError as e:
        return die(str(e))
    for m, d in res.comparisons.items():
        for s, c in d.items():
            print(
                f"{m:28s} {s:15s} n={c.n:6d}  A-B {c.mean_diff:+.5g} "
                f"[{c.ci_low:+.5g}, {c.ci_high:+.5g}]  p={c.wilcoxon_p:.3g}"
            )
    print(f"wrote {res.files['md']}")
    return 0
