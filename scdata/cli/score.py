"""``scdata score SPLIT COMPLETIONS --out DIR``: score completions against a split (or a folder
of splits): scores.csv, summary.json / summary.md, missing.txt, unknown.txt, plots/."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

from scdata.cli.common import add_executor_args, die, executor_from_args


def add_parser(subparsers: Any) -> None:
    from scdata.grids import CONVENTIONS, DEFAULT_CONVENTIONS

    p = subparsers.add_parser(
        "score",
        help="score completions against a split: per-sample CSV, summary with CIs, plots",
        description=(
            "Score completions (an .h5 / .npz file or a directory of per-sample .npy/.ply/.pcd/.obj "
            "files; layouts in scdata.metrics.completions) against SPLIT (a split file, or a "
            "split folder: every split file in it). Metrics in metres (camera frame), no x1000."
        ),
    )
    p.add_argument("split", help="a split file (.h5) or a folder of split files")
    p.add_argument("completions", help="completions: .h5 / .npz file or a directory")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--frame",
        choices=("camera", "object", "normalized"),
        default=None,
        help="frame of the completion points / meshes (default: the file's attribute, else camera)",
    )
    p.add_argument(
        "--normalization",
        choices=("partial_bbox", "gt_bbox"),
        default=None,
        help="for --frame normalized: whose bounding box (gt_bbox uses the ground truth)",
    )
    p.add_argument(
        "--grid-convention",
        default=None,
        choices=CONVENTIONS,
        help="convention of 40^3 grid completions",
    )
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
    p.add_argument("--confidence-tau", type=float, default=0.01, help="metres (default 0.01)")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples (default 1000)")
    p.add_argument("--chunk-size", type=int, default=256, help="samples per parallel task")
    p.add_argument("--label", default=None, help="a name for these completions (e.g. the model)")
    p.add_argument("--seed", type=int, default=0, help="seed for mesh sampling and the bootstrap")
    p.add_argument("--no-resume", action="store_true", help="ignore partial results in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    add_executor_args(p)
    p.set_defaults(func=run)


def _split_files(path: Path) -> list[Path]:
    from scdata.splits.reader import SplitFileError, open_split

    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such split file or folder")
    out = []
    for f in sorted(path.glob("*.h5")):
        try:
            with open_split(f, grids=None):
                out.append(f)
        except SplitFileError:
            continue
    if not out:
        raise FileNotFoundError(f"{path}: no split files (*.h5) in the folder")
    return out


def run(args: argparse.Namespace) -> int:
    from scdata.completion import CompletionError
    from scdata.metrics.completions import open_completions
    from scdata.metrics.scoring import ScoreConfig, score_split
    from scdata.splits.reader import SplitFileError

    try:
        cfg = ScoreConfig(
            conventions=tuple(c.strip() for c in args.conventions.split(",") if c.strip()),
            taus=tuple(float(t) for t in args.taus.split(",") if t.strip()),
            fps_points=args.fps_points or None,
            mesh_points=args.mesh_points,
            seed=args.seed,
            confidence_tau=args.confidence_tau,
        )
        executor = executor_from_args(args)
        splits = _split_files(Path(args.split))
        source = open_completions(
            args.completions,
            frame=args.frame,
            normalization=args.normalization,
            grid_convention=args.grid_convention,
        )
    except (ValueError, FileNotFoundError, CompletionError, SplitFileError) as e:
        return die(str(e))
    out = Path(args.out)
    common: dict[str, Any] = {
        "config": cfg,
        "executor": executor,
        "progress": not args.no_progress,
        "resume": not args.no_resume,
        "label": args.label,
        "chunk_size": args.chunk_size,
        "plots": not args.no_plots,
        "n_boot": args.n_boot,
        "log": _say,
    }
    try:
        if len(splits) == 1 and Path(args.split).is_file():
            # score_split locks ``out`` itself
            summary = score_split(splits[0], source, out, **common).summary
        else:
            from scdata.locking import output_lock

            out.mkdir(parents=True, exist_ok=True)
            # the folder's own files: locked here; each split's subfolder by score_split
            with output_lock(out, "score", _say):
                summary = _score_folder(args, splits, source, out, cfg, common)
    except (ValueError, CompletionError, SplitFileError) as e:
        return die(str(e))
    except OSError as e:  # LockError (another run on --out), unwritable folder, full disk
        return die(e.strerror if e.filename is None and e.strerror else str(e))
    for s, ent in summary["splits"].items():
        head = [m for m in ent["metrics"] if m.startswith(("jaccard_surface_", "chamfer_l1"))]
        vals = ", ".join(f"{m} {ent['metrics'][m]['mean']:.4g}" for m in head)
        print(
            f"{s:15s} {ent['n_samples']:7d} samples ({ent['n_ok']} ok, {ent['n_missing']} missing, "
            f"{ent['n_invalid']} invalid, {ent['n_failed']} failed)  {vals}"
        )
    print(f"wrote {out / 'scores.csv'}, {out / 'summary.md'}", file=sys.stderr)
    return 0


def _say(message: str) -> None:
    print(message, file=sys.stderr)


def _score_folder(
    args: argparse.Namespace,
    splits: list[Path],
    source: Any,
    out: Path,
    cfg: Any,
    common: dict[str, Any],
) -> dict[str, Any]:
    """Score every split file into ``out/<split>/``, then the pooled files into ``out``."""
    from scdata.metrics.scoring import (
        atomic_write_text,
        run_record,
        score_split,
        summarize_rows,
        write_rows_csv,
        write_summary,
    )

    runs = [score_split(f, source, out / f.stem, warn_unknown=False, **common) for f in splits]
    rows = [r for run_ in runs for r in run_.rows]
    in_any = set().union(*({str(r["sample_id"]) for r in run_.rows} for run_ in runs))
    unknown = sorted(set(source.ids()) - in_any)
    missing = [m for run_ in runs for m in run_.missing]
    bw = [w for run_ in runs for w in run_.bounds_warnings]
    if unknown:
        warnings.warn(
            f"{len(unknown)} completion id(s) are in no split (listed in "
            f"{out / 'unknown.txt'}): {', '.join(unknown[:5])}",
            stacklevel=1,
        )
    write_rows_csv(rows, out / "scores.csv")
    atomic_write_text(out / "missing.txt", "".join(f"{m}\n" for m in missing))
    atomic_write_text(out / "unknown.txt", "".join(f"{u}\n" for u in unknown))
    summary = summarize_rows(rows, n_boot=args.n_boot, seed=args.seed)
    for run_ in runs:  # pooled confidence / calibration records of each split
        rec = run_.summary["splits"].get(run_.split, {})
        for k in ("confidence", "calibration"):
            if k in rec:
                summary["splits"][run_.split][k] = rec[k]
    summary["run"] = run_record(
        cfg,
        source.describe(),
        args.label,
        {run_.split: str(run_.split_path) for run_ in runs},
        missing,
        unknown,
        bw,
    )
    write_summary(summary, out)
    if not args.no_plots:
        from scdata.report.plots import save_score_plots

        save_score_plots(
            rows,
            summary,
            out / "plots",
            curves={r.split: r.confidence_curve for r in runs},
            calibrations={r.split: r.calibrations for r in runs},
        )
    return summary
