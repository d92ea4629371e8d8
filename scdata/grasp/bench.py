"""``scdata bench --grasp``: grasp success of every benchmarked model's completions, next to
its Jaccard, from the completions the bench saved (``BenchConfig.save_completions``:
``<out>/completions/<adapter>/<split>/<object>/<view id>.npy``, camera frame).

Each (adapter, split) is a :func:`scdata.grasp.run.grasp_split` run on the samples the bench
scored, written to ``<out>/grasp/<adapter>/<split>/``; :func:`grasp_table` is the report's
table (rows: models; per split: top-1 grasp success with its 95% CI, the top-k success rate,
and the grasp run's Jaccard), :func:`grasp_figures` the grasp figure of each model on the last
split.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from scdata.grasp.run import GraspConfig, GraspRun, grasp_split
from scdata.parallel import ExecutorSpec


def completions_dir(out_dir: str | os.PathLike[str], adapter: str, split: str) -> Path:
    """Where the bench saved ``adapter``'s completions of ``split``."""
    return Path(out_dir) / "completions" / adapter / split


def grasp_bench(
    result: Any,
    config: GraspConfig | None = None,
    executor: ExecutorSpec | None = None,
    *,
    meshes: str | os.PathLike[str] | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
    resume: bool = True,
    n_boot: int = 1000,
    grid_convention: str = "varley",
    figure: bool = True,
    log: Callable[[str], None] | None = None,
) -> dict[tuple[str, str], GraspRun]:
    """Grasp-score every (adapter, split) of a :class:`scdata.runs.bench.BenchResult` whose
    completions were saved; returns ``(adapter, split) -> GraspRun``. ``grid_convention``: the
    convention of saved 40^3 grid completions (the files do not say; the built-in voxel
    wrapper's is ``varley``). ``figure``: each run's ``grasps.png``."""
    from scdata.completions import open_completions
    from scdata.splits.reader import open_split

    cfg = config or GraspConfig()
    out = Path(result.out_dir)
    runs: dict[tuple[str, str], GraspRun] = {}
    for run in result.runs:
        a, s = run.adapter, run.split
        src = completions_dir(out, a, s)
        if not src.is_dir():
            raise ValueError(
                f"{src}: no saved completions of {a} on {s} (bench --grasp saves them; rerun it)"
            )
        with open_split(result.split_paths[s], grids=None) as sp:
            idx = [sp.index_of(str(r["sample_id"])) for r in run.rows]
        runs[a, s] = grasp_split(
            result.split_paths[s],
            open_completions(src, frame="camera", grid_convention=grid_convention),
            out / "grasp" / a / s,
            cfg,
            executor,
            meshes=meshes,
            cache_dir=cache_dir,
            progress=progress,
            resume=resume,
            label=a,
            n_boot=n_boot,
            figure=figure,
            indices=idx,
            log=log,
        )
    return runs


def _cell(d: dict[str, Any] | None, ci: bool = True) -> str:
    if not d or not d.get("n"):
        return "n/a"
    s = f"{d['mean']:.3f}"
    if ci:
        s += f" [{d['ci_low']:.3f}, {d['ci_high']:.3f}]"
    return s


def grasp_table(
    runs: dict[tuple[str, str], GraspRun], adapters: Sequence[str], splits: Sequence[str]
) -> Any:
    """The report's grasp table (a :class:`scdata.report.tables.Table`)."""
    from scdata.report.tables import Table

    any_run = next(iter(runs.values()), None)
    k = any_run.summary["run"]["config"]["top_k"] if any_run else 0
    jc = (
        f"jaccard_surface_{any_run.summary['run']['config']['jaccard_convention']}"
        if any_run
        else "jaccard"
    )
    header = ["model"]
    for s in splits:
        header += [f"{s}: grasp top-1 [95% CI]", f"{s}: top-{k} rate", f"{s}: {jc}"]
    rows = []
    for a in adapters:
        r = [a]
        for s in splits:
            gr = runs.get((a, s))
            e = gr.summary["splits"].get(s) if gr else None
            r += [
                _cell(e["top1_success"]) if e else "n/a",
                _cell(e["topk_success_rate"], ci=False) if e else "n/a",
                _cell(e[jc], ci=False) if e else "n/a",
            ]
        rows.append(r)
    support = any_run.summary["run"]["config"]["sim"]["support"] if any_run else "n/a"
    note = (
        "Grasp success: antipodal grasps planned on each completion and executed on the "
        "ground truth in MuJoCo (a 2F-85-sized parallel-jaw gripper; approach, close, lift "
        "under gravity, translational and rotational shakes); top-1 = the best-ranked grasp "
        f"held (mean over samples, percentile-bootstrap 95% CI); top-{k} rate = share of the "
        f"{k} best grasps that held. Support: {_support_words(support)}. Per-sample results, "
        "outcome shares and correlations with Jaccard and chamfer (with bootstrap CIs): "
        "grasp/<model>/<split>/."
    )
    return Table("Grasp success by split", header, rows, note)


def _support_words(support: str) -> str:
    if support == "plane":
        return "a table under each object at its lowest point (gravity world -z)"
    return "none (the object floats where the camera saw it)"


def grasp_object_table(
    runs: dict[tuple[str, str], GraspRun], adapters: Sequence[str], splits: Sequence[str]
) -> Any:
    """Per-object top-1 grasp success (the seed's Fig. 7 is per object): rows objects x
    splits, a column per model, each cell ``mean (n)`` over that object's samples."""
    from scdata.report.tables import Table

    header = ["split", "object", *[f"{a}: top-1 (n)" for a in adapters]]
    rows = []
    for s in splits:
        objs = sorted(
            {o for a in adapters if (a, s) in runs
             for o in runs[a, s].summary["splits"].get(s, {}).get("by_object", {})}
        )  # fmt: skip
        for o in objs:
            r = [s, o]
            for a in adapters:
                gr = runs.get((a, s))
                d = gr.summary["splits"].get(s, {}).get("by_object", {}).get(o) if gr else None
                r.append(f"{d['top1_success']:.3f} ({d['n']})" if d else "n/a")
            rows.append(r)
    note = "Top-1 grasp success per object and split: mean over its samples, (n) samples."
    return Table("Grasp success by object", header, rows, note)


def grasp_figures(
    runs: dict[tuple[str, str], GraspRun], adapters: Sequence[str], splits: Sequence[str]
) -> list[tuple[str, Path]]:
    """(caption, path) of each model's grasp figure on the last split."""
    if not splits:
        return []
    s = splits[-1]
    out = []
    for a in adapters:
        gr = runs.get((a, s))
        if gr is not None and "figure" in gr.files:
            out.append(
                (f"{s}: grasps of {a} (partial, completion, ground truth)", gr.files["figure"])
            )
    return out


#: The key of :func:`grasp_report_extras`'s per-sample grasp rows (for the Table 1 re-run).
TABLE1_GRASP_ROWS = "table1_grasp_rows"


def grasp_report_extras(
    result: Any,
    *,
    top_k: int = 5,
    support: str = "plane",
    meshes: str | None = None,
    cache_dir: str | None = None,
    executor: ExecutorSpec | None = None,
    progress: bool = True,
    resume: bool = True,
    figures: bool = True,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """``bench --grasp``: grasp success of every model's completions (:mod:`scdata.grasp`), as
    the extra table and figures of the report (:func:`scdata.runs.bench.run_bench_report`'s
    ``report_extras``). ``result``: a :class:`scdata.runs.bench.BenchResult`. ``figures``:
    False (``bench --no-plots``) draws none."""
    from scdata.grasp.simulate import SimConfig

    cfg = GraspConfig(top_k=top_k, sim=SimConfig(support=support))
    gruns = grasp_bench(result, cfg, executor, meshes=meshes, cache_dir=cache_dir,
                        progress=progress, resume=resume, figure=figures, log=log)  # fmt: skip
    names, splits = list(result.adapters), list(result.splits)
    return {"extra_tables": [grasp_table(gruns, names, splits), grasp_object_table(gruns, names, splits)],
            "extra_figures": grasp_figures(gruns, names, splits) if figures else [],
            # per-sample grasp results, for --table published (not a write_report argument)
            TABLE1_GRASP_ROWS: [{"adapter": a, **r} for (a, _), g in gruns.items()
                                for r in g.samples]}  # fmt: skip
