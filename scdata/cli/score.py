"""``scdata score SPLIT COMPLETIONS --out DIR``: score completions against a split (or a folder
of splits): scores.csv, summary.json / summary.md, missing.txt, unknown.txt, plots/."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from scdata.cli.common import (
    add_completion_args,
    add_executor_args,
    add_seed,
    add_split_and_completions,
    die,
    executor_from_args,
    splits_and_completions_from_args,
)
from scdata.cli.logs import info
from scdata.jobs import to_jsonable
from scdata.runs.files import headline_lines, score_json


def add_parser(subparsers: Any) -> None:
    from scdata.grids import CONVENTIONS, DEFAULT_CONVENTIONS
    from scdata.mesh import CENTERS

    p = subparsers.add_parser(
        "score",
        help="score completions against a split: per-sample CSV, summary with CIs, plots",
        description=(
            "Score completions (an .h5 / .npz file or a directory of per-sample .npy/.ply/.pcd/.obj "
            "files; layouts in scdata.completions) against SPLIT (a split file, or a "
            "split folder: every split file in it). Metrics in metres (camera frame), no x1000."
        ),
    )
    add_split_and_completions(p)
    add_completion_args(p, index=True)
    p.add_argument(
        "--conventions",
        default=",".join(DEFAULT_CONVENTIONS),
        help=f"grid conventions to score Jaccard in, comma-separated (default "
        f"{','.join(DEFAULT_CONVENTIONS)}; known: {', '.join(CONVENTIONS)})",
    )
    p.add_argument(
        "--taus",
        default="0.005,0.01,0.02",
        help="F-score thresholds in metres (default 0.005,0.01,0.02)",
    )
    p.add_argument(
        "--fps-points",
        type=int,
        default=16384,
        help="FPS predictions to this many points before surface Jaccard; 0 = all (default 16384)",
    )
    p.add_argument("--mesh-points", type=int, default=16384, help="points sampled on meshes")
    p.add_argument(
        "--gt-meshes",
        default=None,
        metavar="DIR",
        help="folder of the objects' ground-truth mesh files (as given to scdata render; each "
        "file's sha256 must match the split's): adds USN's mesh Jaccard jaccard_mesh_usn",
    )
    p.add_argument("--mesh-method", default="varley",
                   choices=["varley", "varley-corrected", "marching-cubes"],
                   help="with --gt-meshes: how grid completions are meshed (default varley: "
                   "the published reconstruction USN used; scdata.reconstruction)")  # fmt: skip
    p.add_argument("--gt-center", default="bbox", choices=CENTERS,
                   help="with --gt-meshes: the --center the shards were rendered with")  # fmt: skip
    p.add_argument("--gt-scale", type=float, default=1.0,
                   help="with --gt-meshes: the --scale the shards were rendered with")  # fmt: skip
    p.add_argument("--gt-up-axis", default="auto", choices=["auto", "z", "y"],
                   help="with --gt-meshes: the --up-axis the shards were rendered with")  # fmt: skip
    p.add_argument("--confidence-tau", type=float, default=0.01, help="metres (default 0.01)")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples (default 1000)")
    p.add_argument("--chunk-size", type=int, default=256, help="samples per parallel task")
    p.add_argument("--label", default=None, help="a name for these completions (e.g. the model)")
    add_seed(p, what="seed for mesh sampling and the bootstrap")
    p.add_argument("--no-verify", action="store_true",
                   help="score a split file even when its recorded split name or sha256 differs "
                        "from its file name / manifest.json (recorded in the provenance)")  # fmt: skip
    p.add_argument("--no-resume", action="store_true", help="ignore partial results in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 when any sample is not ok (default: only when none is)")  # fmt: skip
    p.add_argument("--json", action="store_true",
                   help="print a machine-readable summary on stdout (messages go to stderr)")  # fmt: skip
    add_executor_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from scdata.completion import CompletionError
    from scdata.mesh import LoadOptions
    from scdata.metrics.schema import ScoreConfig
    from scdata.runs.score import score_folder, score_problems, score_split
    from scdata.splits.reader import SplitFileError

    try:
        cfg = ScoreConfig(
            conventions=tuple(c.strip() for c in args.conventions.split(",") if c.strip()),
            taus=tuple(float(t) for t in args.taus.split(",") if t.strip()),
            fps_points=args.fps_points or None,
            mesh_points=args.mesh_points,
            seed=args.seed,
            confidence_tau=args.confidence_tau,
            mesh_method=args.mesh_method,
        )
        executor = executor_from_args(args)
        gt_load = LoadOptions(up_axis=args.gt_up_axis, scale=args.gt_scale, center=args.gt_center)
        splits, source = splits_and_completions_from_args(args)
    except (ValueError, FileNotFoundError, CompletionError, SplitFileError) as e:
        return die(str(e))
    out = Path(args.out)
    common: dict[str, Any] = {
        "executor": executor,
        "progress": not args.no_progress,
        "resume": not args.no_resume,
        "label": args.label,
        "chunk_size": args.chunk_size,
        "plots": not args.no_plots,
        "n_boot": args.n_boot,
        "log": say,
        "gt_meshes": args.gt_meshes,
        "gt_load": gt_load,
        "verify": not args.no_verify,
    }
    try:
        if len(splits) == 1 and Path(args.split).is_file():
            summary = score_split(splits[0], source, out, cfg, **common).summary
        else:
            summary = score_folder(splits, source, out, cfg, **common).summary
    except (ValueError, CompletionError, SplitFileError) as e:
        return die(str(e))
    except OSError as e:  # LockError (another run on --out), unwritable folder, full disk
        return die(e.strerror if e.filename is None and e.strerror else str(e))
    problems = score_problems(summary, strict=args.strict)
    if args.json:
        print(json.dumps(to_jsonable(score_json(summary, out, problems)), indent=2))
    else:
        print(headline_lines(summary))
    info(f"wrote {out / 'scores.csv'}, {out / 'summary.md'}")
    for pr in problems:
        print(f"scdata: error: {pr}", file=sys.stderr)
    return 1 if problems else 0


def say(message: str) -> None:
    info(message)
