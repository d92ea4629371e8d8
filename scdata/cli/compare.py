"""``scdata compare RESULTS_A RESULTS_B --out DIR``: paired differences of two score runs."""

from __future__ import annotations

import argparse
from typing import Any

from scdata.cli.common import add_seed, die
from scdata.cli.logs import info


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
    p.add_argument("results_a", help="score folder (or scores.csv) of A; a bench scores.csv may "
                   "hold several adapters (then both A and B may come from it)")  # fmt: skip
    p.add_argument("results_b", nargs="?", default=None,
                   help="score folder (or scores.csv) of B (default: RESULTS_A)")  # fmt: skip
    p.add_argument("--a", dest="name_a", metavar="NAME", default=None,
                   help="the run of RESULTS_A to use as A: an adapter of a bench scores.csv "
                        "(needed when the file holds several)")  # fmt: skip
    p.add_argument("--b", dest="name_b", metavar="NAME", default=None,
                   help="the run to use as B (from RESULTS_B, else from RESULTS_A)")  # fmt: skip
    p.add_argument(
        "--metric",
        action="append",
        default=None,
        help="metric to compare (repeatable; default: surface/filled Jaccard, chamfer_l1, fscore@0.01)",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples (default 1000)")
    add_seed(p, what="bootstrap seed")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from scdata.runs.compare import compare_lines as comparison_lines
    from scdata.runs.compare import compare_results

    try:
        res = compare_results(
            args.results_a,
            args.results_b,
            args.out,
            metrics=args.metric,
            n_boot=args.n_boot,
            seed=args.seed,
            plots=not args.no_plots,
            name_a=args.name_a,
            name_b=args.name_b,
        )
    except (ValueError, OSError) as e:
        return die(str(e))
    print(f"A = {res.label_a}, B = {res.label_b}; differences A - B")
    for line in comparison_lines(res):
        print(line)
    info(f"wrote {res.files['md']}")
    return 0
