"""Grasp success of completions on a split: plan on each completion, execute on the ground
truth, score per sample and per split (``scdata grasp``).

Per sample (``samples.csv``): ``status`` (ok / missing / invalid / failed, as in
``scdata score``: a missing completion is counted, never scored), the planner's counts,
``top1_outcome``, ``top1_success`` (the best-ranked grasp held), ``topk_success_rate`` (share
of the ``top_k`` best grasps that held; ranks the planner could not fill count as
``no_candidate`` failures), ``topk_any`` (at least one held), and the completion's
``jaccard_surface_<convention>`` and ``chamfer_l1`` (as ``scdata score`` computes them), for the
correlation. Per trial (``trials.csv``): rank, outcome, the grasp pose (camera frame: centre,
closing and approach axes), width, quality, score, confidence at the contacts, the planned and
achieved contact points, the opening after closing and the object's displacement in the
gripper. Per split (``summary.json`` / ``summary.md``): success rates with bootstrap CIs
(:func:`scdata.metrics.stats.summarize`), the outcome shares of the top-1 grasps and of all
trials, Spearman and Pearson correlations of the success rates with Jaccard and chamfer across
samples, per-object success rates, and every parameter.

Seeded and deterministic: each sample's planner RNG is keyed by the seed and its id, MuJoCo
is deterministic, and the files hold no timings or paths that vary, so a rerun writes
byte-identical results. Runs are chunked, resumable (``.partial/``) and locked like
``scdata score``, through the same driver (:func:`scdata.chunks.run_chunks`): a chunk's
fingerprint covers its samples and their completions, and a damaged chunk is redone with a
warning naming it.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scdata.bounds import bounded, check_bounds
from scdata.chunks import Chunk, plan_chunks, progress_bar, run_chunks
from scdata.completion import Completion, CompletionError
from scdata.grasp.decompose import DecompositionConfig, default_cache_dir, object_body
from scdata.grasp.gripper import GripperSpec
from scdata.grasp.groundtruth import resolve_meshes
from scdata.grasp.planner import RANKINGS, PlannerConfig, plan_grasps, planner_rng
from scdata.grasp.simulate import OUTCOMES, SimConfig
from scdata.groundtruth import MeshRef, check_against_surface
from scdata.jobs import (
    ChunkStore,
    fingerprint,
    package_versions,
    remove_empty_dirs,
    remove_stale_temporaries,
    safe_component,
    sha256_file,
    to_jsonable,
    write_rows_csv,
)
from scdata.parallel import ExecutorSpec, parallel_map

DEFAULT_CHUNK_SIZE = 16
FAILURES = tuple(o for o in OUTCOMES if o != "success")
SAMPLE_STATUSES = ("ok", "missing", "invalid", "failed")
#: The packages whose versions a grasp run's summary records.
VERSIONED_PACKAGES = ("scdata", "mujoco", "coacd", "open3d-cpu", "open3d", "numpy", "scipy")


@dataclass(frozen=True)
class GraspConfig:
    """Everything a grasp score depends on: the gripper, the planner, the simulation, the
    decomposition (and density), ``top_k`` grasps executed per sample, the ``seed``, the grid
    convention of the Jaccard it is correlated with, and the points sampled on mesh
    completions."""

    gripper: GripperSpec = field(default_factory=GripperSpec)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    decomposition: DecompositionConfig = field(default_factory=DecompositionConfig)
    top_k: int = bounded(5, ge=1)
    seed: int = 0
    jaccard_convention: str = "hyperpcr"
    mesh_points: int = bounded(16384, ge=1)

    def __post_init__(self) -> None:
        check_bounds(self)
        if not math.isclose(self.planner.approach_distance, self.sim.approach_distance):
            raise ValueError(
                "GraspConfig: the planner's approach_distance must equal the simulation's "
                f"({self.planner.approach_distance} != {self.sim.approach_distance})"
            )

    def to_dict(self) -> dict[str, Any]:
        return {
            "gripper": self.gripper.to_dict(),
            "planner": self.planner.to_dict(),
            "sim": self.sim.to_dict(),
            "decomposition": self.decomposition.to_dict(),
            "top_k": self.top_k,
            "seed": self.seed,
            "jaccard_convention": self.jaccard_convention,
            "mesh_points": self.mesh_points,
        }


def sample_columns(cfg: GraspConfig) -> list[str]:
    return [
        "split", "sample_id", "object", "view", "source", "status", "reason", "kind",
        "n_points", "n_candidates", "n_checked", "n_collision_free", "n_grasps",
        "top1_outcome", "top1_success", "topk_success_rate", "topk_any",
        f"jaccard_surface_{cfg.jaccard_convention}", "chamfer_l1",
    ]  # fmt: skip


TRIAL_COLUMNS = [
    "split", "sample_id", "object", "view", "rank", "outcome", "success",
    "center_x", "center_y", "center_z", "closing_x", "closing_y", "closing_z",
    "approach_x", "approach_y", "approach_z", "width", "quality", "score", "confidence",
    "planned_a_x", "planned_a_y", "planned_a_z", "planned_b_x", "planned_b_y", "planned_b_z",
    "achieved_a_x", "achieved_a_y", "achieved_a_z", "achieved_b_x", "achieved_b_y", "achieved_b_z",
    "opening", "displacement",
]  # fmt: skip


def _nan_trial(sample_row: Mapping[str, Any], rank: int, outcome: str) -> dict[str, Any]:
    row: dict[str, Any] = {c: float("nan") for c in TRIAL_COLUMNS}
    row.update({k: sample_row[k] for k in ("split", "sample_id", "object", "view")})
    row.update(rank=rank, outcome=outcome, success=0)
    return row


# -- one chunk ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Task:
    split_path: str
    split_name: str
    start: int
    indices: tuple[int, ...]
    completions: Any
    config: GraspConfig
    meshes: dict[str, MeshRef]
    no_mesh: dict[str, str]
    cache_dir: str
    store: ChunkStore  # the run's chunk results (scdata.jobs)
    fingerprint: str  # of this chunk's inputs


def _camera_points(
    comp: Completion, sample: Any, cfg: GraspConfig
) -> tuple[np.ndarray, np.ndarray | None]:
    from scdata.metrics.convert import to_camera_points

    pts, conf = to_camera_points(comp, sample, cfg.mesh_points, cfg.seed)
    sid = sample.sample_id
    if len(pts) == 0:
        raise CompletionError(f"{sid}: the completion has no points")
    if not np.isfinite(pts).all():
        raise CompletionError(f"{sid}: the completion has NaN or inf coordinates")
    if conf is not None and (not np.isfinite(conf).all() or conf.min() < 0 or conf.max() > 1):
        raise CompletionError(f"{sid}: confidence must be finite and in [0, 1]")
    return pts, conf


class _Bodies:
    """Per-worker simulators, one per object (built on first use)."""

    def __init__(self, task: _Task) -> None:
        self.task = task
        self.sims: dict[str, Any] = {}

    def get(self, name: str, gt_points_object: np.ndarray) -> Any:
        if name not in self.sims:
            from scdata.grasp.simulate import GraspSimulator

            ref = self.task.meshes[name]
            mesh = ref.load()
            check_against_surface(mesh, gt_points_object, name)
            cfg = self.task.config
            body = object_body(name, mesh, ref.sha256, cfg.decomposition, self.task.cache_dir)
            self.sims = {name: GraspSimulator(body, cfg.gripper, cfg.sim)}  # one object at a time
        return self.sims[name]


def grasp_sample(
    sample: Any, completion: Completion | None, config: GraspConfig, simulator: Any
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Plan on ``completion`` and execute the ``top_k`` grasps on ``simulator`` (the sample's
    ground-truth object): the sample row and its trial rows."""
    from scdata.metrics.sample import score_sample
    from scdata.metrics.schema import ScoreConfig

    cfg = config
    jc = f"jaccard_surface_{cfg.jaccard_convention}"
    row: dict[str, Any] = {c: float("nan") for c in sample_columns(cfg)}
    row.update(
        sample_id=sample.sample_id, object=sample.object_name, view=sample.view_id,
        source=sample.object_source, reason="", kind="", top1_outcome="",
        n_points=0, n_candidates=0, n_checked=0, n_collision_free=0, n_grasps=0,
    )  # fmt: skip
    if completion is None:
        row.update(status="missing", reason="no completion for this sample")
        return row, []
    row["kind"] = completion.kind
    try:
        pts, conf = _camera_points(completion, sample, cfg)
    except CompletionError as e:
        row.update(status="invalid", reason=str(e))
        return row, []
    notes = []
    sc = score_sample(
        sample,
        completion,
        ScoreConfig(
            conventions=(cfg.jaccard_convention,),
            taus=(0.01,),
            mesh_points=cfg.mesh_points,
            seed=cfg.seed,
        ),
    )
    row[jc], row["chamfer_l1"] = sc[jc], sc["chamfer_l1"]
    pcfg = cfg.planner
    if pcfg.rank == "confidence" and conf is None:
        pcfg = PlannerConfig(**{**asdict(pcfg), "rank": "antipodal"})
        notes.append("no confidence: ranked by antipodal quality")
    # the table is part of the scene the robot sees, not of the completion (scdata.grasp.scene)
    support = simulator.support_plane(sample.camera_from_object)
    plan = plan_grasps(
        pts, cfg.top_k, cfg.gripper, pcfg, conf, planner_rng(cfg.seed, sample.sample_id), support
    )
    row.update(
        n_points=plan.n_points, n_candidates=plan.n_candidates, n_checked=plan.n_checked,
        n_collision_free=plan.n_collision_free, n_grasps=len(plan.grasps),
    )  # fmt: skip
    row["split"] = ""
    trials = []
    for rank in range(1, cfg.top_k + 1):
        if rank > len(plan.grasps):
            trials.append(_nan_trial(row, rank, "no_candidate"))
            continue
        gk = plan.grasps[rank - 1]
        res = simulator.run(sample.camera_from_object, gk.rotation, gk.center)
        t = _nan_trial(row, rank, res.outcome)
        t["success"] = int(res.success)
        for i, ax in enumerate("xyz"):
            t[f"center_{ax}"] = float(gk.center[i])
            t[f"closing_{ax}"] = float(gk.rotation[i, 0])
            t[f"approach_{ax}"] = float(gk.rotation[i, 2])
            for j, side in enumerate("ab"):
                t[f"planned_{side}_{ax}"] = float(gk.contacts[j, i])
                t[f"achieved_{side}_{ax}"] = float(res.achieved_contacts[j, i])
        t.update(width=gk.width, quality=gk.quality, score=gk.score, confidence=gk.confidence,
                 opening=res.opening, displacement=res.displacement)  # fmt: skip
        trials.append(t)
    succ = [int(t["success"]) for t in trials]
    row.update(
        status="ok",
        reason="; ".join(notes),
        top1_outcome=trials[0]["outcome"],
        top1_success=succ[0],
        topk_success_rate=sum(succ) / len(succ),
        topk_any=int(any(succ)),
    )
    return row, trials


def _run_task(task: _Task) -> int:
    """Grasp-score one chunk and commit its sample and trial rows (JSON) to the chunk store;
    returns how many samples it did."""
    from scdata.splits.reader import open_split

    cfg = task.config
    grids = [(cfg.jaccard_convention, "gt_surface"), (cfg.jaccard_convention, "gt_filled")]
    with open_split(task.split_path, grids=grids) as sp:
        samples = [sp[i] for i in task.indices]
    bodies = _Bodies(task)
    rows, trials = [], []
    for s in samples:
        try:
            comp = task.completions.get(s.sample_id)
        except CompletionError as e:
            row, tr = grasp_sample(s, None, cfg, None)
            row.update(status="invalid", reason=str(e))
        else:
            if comp is not None and s.object_name not in task.meshes:
                row, tr = grasp_sample(s, None, cfg, None)
                row.update(
                    status="failed",
                    reason=task.no_mesh.get(s.object_name, "no mesh"),
                    kind=comp.kind,
                )
            else:
                try:
                    sim = (
                        bodies.get(s.object_name, s.gt_points_object) if comp is not None else None
                    )
                    row, tr = grasp_sample(s, comp, cfg, sim)
                except Exception as e:  # a bad sample never stops the run: recorded with the reason
                    row, tr = grasp_sample(s, None, cfg, None)
                    row.update(status="failed", reason=f"{type(e).__name__}: {e}")
        row["split"] = task.split_name
        for t in tr:
            t["split"] = task.split_name
        rows.append(row)
        trials.extend(tr)
    task.store.commit(
        task.start, task.fingerprint, {"json": json.dumps({"samples": rows, "trials": trials})}
    )
    return len(rows)


def _read_chunk(store: ChunkStore, start: int, expected: Sequence[str]) -> Any:
    """A committed chunk's ``(samples, trials)`` rows; ``ValueError`` (or another of
    :data:`scdata.chunks.DAMAGED`) when it is damaged: not JSON, not the two lists, or sample
    rows other than the ``expected`` sample ids in order."""
    d = json.loads(store.read_text(start, "json"))
    samples, trials = d["samples"], d["trials"]
    if not isinstance(samples, list) or not isinstance(trials, list):
        raise ValueError("samples and trials must be lists")
    if [str(r.get("sample_id")) for r in samples] != [str(e) for e in expected]:
        raise ValueError(f"{len(samples)} sample rows that are not the chunk's {len(expected)}")
    return samples, trials


def _decompose_task(args: tuple[MeshRef, DecompositionConfig, str]) -> str:
    ref, dcfg, cache_dir = args
    return object_body(ref.name, ref.load(), ref.sha256, dcfg, cache_dir).cache_key


# -- statistics -----------------------------------------------------------------------------
def _pearson_along(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    """Pearson r of paired samples along ``axis`` (NaN where either is constant)."""
    xc = x - x.mean(axis=axis, keepdims=True)
    yc = y - y.mean(axis=axis, keepdims=True)
    den = np.sqrt((xc * xc).sum(axis=axis) * (yc * yc).sum(axis=axis))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (xc * yc).sum(axis=axis) / np.where(den > 0, den, 1.0), np.nan)


def _spearman_along(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    from scipy.stats import rankdata

    return _pearson_along(rankdata(x, axis=axis), rankdata(y, axis=axis), axis)


def _correlations(
    xs: Sequence[float], ys: Sequence[float], n_boot: int = 1000, seed: int = 0
) -> dict[str, Any]:
    """Spearman and Pearson correlations with their p-values (scipy) and paired
    percentile-bootstrap 95% CIs (``scipy.stats.bootstrap``, ``n_boot`` resamples of the
    samples; resamples where either score is constant are left out)."""
    from scipy.stats import bootstrap, pearsonr, spearmanr

    x = np.asarray(xs, np.float64)
    y = np.asarray(ys, np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    nan = float("nan")
    out: dict[str, Any] = {
        "n": len(x),
        "spearman_rho": nan,
        "spearman_p": nan,
        "spearman_ci": [nan, nan],
        "pearson_r": nan,
        "pearson_p": nan,
        "pearson_ci": [nan, nan],
        "n_boot": n_boot,
    }
    if len(x) >= 3 and np.ptp(x) > 0 and np.ptp(y) > 0:
        s = spearmanr(x, y)
        p = pearsonr(x, y)
        out.update(spearman_rho=float(s.statistic), spearman_p=float(s.pvalue),
                   pearson_r=float(p.statistic), pearson_p=float(p.pvalue))  # fmt: skip
        for key, fn in (("spearman_ci", _spearman_along), ("pearson_ci", _pearson_along)):
            # the bootstrap distribution, then percentiles over its finite values (a resample
            # of binary successes can be constant: its correlation is undefined, not 0)
            with warnings.catch_warnings():  # scipy warns of the NaN resamples left out below
                warnings.simplefilter("ignore")
                res = bootstrap(
                    (x, y), fn, paired=True, vectorized=True, n_resamples=int(n_boot),
                    method="percentile", random_state=np.random.default_rng(seed),
                )  # fmt: skip
            dist = np.asarray(res.bootstrap_distribution, np.float64)
            dist = dist[np.isfinite(dist)]
            if len(dist):
                lo, hi = np.quantile(dist, [0.025, 0.975])
                out[key] = [float(lo), float(hi)]
    return out


def _shares(outcomes: Sequence[str]) -> dict[str, float]:
    n = len(outcomes)
    return {o: (outcomes.count(o) / n if n else float("nan")) for o in OUTCOMES}


def summarize_grasps(
    samples: Sequence[Mapping[str, Any]],
    trials: Sequence[Mapping[str, Any]],
    cfg: GraspConfig,
    n_boot: int = 1000,
) -> dict[str, Any]:
    """Per split (and per object within it): success rates with bootstrap CIs, outcome shares,
    correlations with Jaccard and chamfer."""
    from scdata.metrics.stats import summarize

    jc = f"jaccard_surface_{cfg.jaccard_convention}"
    out: dict[str, Any] = {"n_boot": n_boot, "seed": cfg.seed, "confidence": 0.95, "splits": {}}
    by_split: dict[str, list[Mapping[str, Any]]] = {}
    for r in samples:
        by_split.setdefault(str(r["split"]), []).append(r)
    for s, rs in by_split.items():
        ok = [r for r in rs if r["status"] == "ok"]
        st = [str(r["status"]) for r in rs]
        tr = [t for t in trials if t["split"] == s]
        rec: dict[str, Any] = {f"n_{k}": st.count(k) for k in SAMPLE_STATUSES}
        rec["n_samples"] = len(rs)
        rec["support"] = (
            "plane (a table under the object at its lowest point)"
            if cfg.sim.support == "plane"
            else "none (no table)"
        )
        rec["n_trials"] = len(tr)
        for m in ("top1_success", "topk_success_rate", "topk_any", jc, "chamfer_l1"):
            rec[m] = summarize([float(r[m]) for r in ok], n_boot=n_boot, seed=cfg.seed).as_dict()
        rec["top1_outcomes"] = _shares([str(r["top1_outcome"]) for r in ok])
        rec["trial_outcomes"] = _shares([str(t["outcome"]) for t in tr])
        rec["correlation"] = {
            f"{a}~{b}": _correlations(
                [float(r[a]) for r in ok], [float(r[b]) for r in ok], n_boot, cfg.seed
            )
            for a in ("top1_success", "topk_success_rate")
            for b in (jc, "chamfer_l1")
        }
        objs: dict[str, list[Mapping[str, Any]]] = {}
        for r in ok:
            objs.setdefault(str(r["object"]), []).append(r)
        rec["by_object"] = {}
        for o, v in sorted(objs.items()):
            t1 = summarize([float(r["top1_success"]) for r in v], n_boot=n_boot, seed=cfg.seed)
            rec["by_object"][o] = {
                "n": len(v),
                "top1_success": t1.mean,
                "top1_ci": [t1.ci_low, t1.ci_high],
                "topk_success_rate": float(np.mean([float(r["topk_success_rate"]) for r in v])),
            }
        out["splits"][s] = rec
    return out


def _g(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{float(v):.{digits}f}"


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """The Markdown tables of a grasp summary."""
    lines = ["# Grasp success", ""]
    label = (summary.get("run") or {}).get("label")
    if label:
        lines += [f"Completions: {label}", ""]
    for s, e in summary["splits"].items():
        jc = next(k for k in e if k.startswith("jaccard_surface_"))
        lines += [
            f"## {s}",
            "",
            f"{e['n_samples']} samples: {e['n_ok']} ok, {e['n_missing']} missing, "
            f"{e['n_invalid']} invalid, {e['n_failed']} failed; {e['n_trials']} trials. "
            f"Support: {e.get('support', 'n/a')}.",
            "",
            "| score | n | mean | 95% CI |",
            "| --- | ---: | ---: | --- |",
        ]
        for m in ("top1_success", "topk_success_rate", "topk_any", jc, "chamfer_l1"):
            d = e[m]
            lines.append(
                f"| {m} | {d['n']} | {_g(d['mean'], 4)} | [{_g(d['ci_low'], 4)}, {_g(d['ci_high'], 4)}] |"
            )
        lines += [
            "",
            "| outcome | share of top-1 grasps | share of all trials |",
            "| --- | ---: | ---: |",
        ]
        for o in OUTCOMES:
            lines.append(f"| {o} | {_g(e['top1_outcomes'][o])} | {_g(e['trial_outcomes'][o])} |")
        lines += ["", "| correlation (across samples) | n | Spearman rho [95% CI] (p) | Pearson r [95% CI] (p) |",
                  "| --- | ---: | ---: | ---: |"]  # fmt: skip
        for k, c in e["correlation"].items():
            sc, pc = c.get("spearman_ci", [None, None]), c.get("pearson_ci", [None, None])
            lines.append(
                f"| {k} | {c['n']} | {_g(c['spearman_rho'])} [{_g(sc[0])}, {_g(sc[1])}] "
                f"({_g(c['spearman_p'], 4)}) | {_g(c['pearson_r'])} [{_g(pc[0])}, {_g(pc[1])}] "
                f"({_g(c['pearson_p'], 4)}) |"
            )
        lines += [
            "",
            "| object | n | top-1 success [95% CI] | top-k success rate |",
            "| --- | ---: | ---: | ---: |",
        ]
        for o, d in e["by_object"].items():
            ci = d.get("top1_ci", [None, None])
            lines.append(
                f"| {o} | {d['n']} | {_g(d['top1_success'])} [{_g(ci[0])}, {_g(ci[1])}] "
                f"| {_g(d['topk_success_rate'])} |"
            )
        lines.append("")
    run = summary.get("run")
    if run:
        lines += ["## Parameters", "", "```json", json.dumps(to_jsonable(run), indent=2), "```", ""]
    return "\n".join(lines)


# -- whole splits ---------------------------------------------------------------------------
@dataclass
class GraspRun:
    """The result of :func:`grasp_split`."""

    split: str
    out_dir: Path
    samples: list[dict[str, Any]]
    trials: list[dict[str, Any]]
    summary: dict[str, Any]
    files: dict[str, Path] = field(default_factory=dict)


def _fingerprint(
    split_path: Path, chosen: Sequence[int], comp: Mapping[str, Any], cfg: GraspConfig, chunk: int
) -> str:
    """Everything a grasp run's results depend on (:func:`scdata.jobs.fingerprint`)."""
    from scdata import __version__

    return fingerprint(
        "grasp", __version__, sha256_file(split_path), list(chosen), comp, cfg.to_dict(), chunk
    )


def grasp_split(
    split: str | os.PathLike[str],
    completions: Any,
    out_dir: str | os.PathLike[str],
    config: GraspConfig | None = None,
    executor: ExecutorSpec | None = None,
    *,
    meshes: str | os.PathLike[str] | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
    resume: bool = True,
    label: str | None = None,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    n_boot: int = 1000,
    figure: bool = True,
    indices: Sequence[int] | None = None,
    log: Callable[[str], None] | None = None,
) -> GraspRun:
    """Grasp-score every sample of one split (see the module docstring); writes
    ``samples.csv``, ``trials.csv``, ``summary.json`` / ``summary.md``, ``missing.txt`` and
    ``grasps.png`` into ``out_dir``. ``completions``: a
    :class:`~scdata.completions.CompletionSource` or a mapping sample id ->
    :class:`~scdata.completion.Completion`. ``meshes``: a folder with the ground-truth meshes of
    objects that are not built-in. ``cache_dir``: where decompositions are cached. ``indices``:
    only these samples of the split (e.g. the bench's seeded subset); default all."""
    from scdata.completions import chunk_completions, chunk_inputs, completion_ids, completions_info
    from scdata.locking import output_lock
    from scdata.splits.reader import open_split

    cfg = config or GraspConfig()
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    split_path = Path(split)
    with open_split(split_path, grids=None) as sp:
        split_name, n_all, all_ids = sp.split_name, len(sp), sp.sample_ids()
        hashes = sp.object_mesh_sha256()
        if cfg.jaccard_convention not in sp.conventions:
            raise ValueError(
                f"{split_path}: no grid convention {cfg.jaccard_convention!r} (has {sp.conventions})"
            )
    if indices is None:
        chosen = list(range(n_all))
    else:
        chosen = sorted({int(i) for i in indices})
        if chosen and (chosen[0] < 0 or chosen[-1] >= n_all):
            raise ValueError(f"{split_path}: sample indices must lie in [0, {n_all})")
    ids = [all_ids[i] for i in chosen]
    n = len(ids)
    found, no_mesh = resolve_meshes(hashes, meshes)
    cdir = str(Path(cache_dir or default_cache_dir()).resolve())
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    safe_component(split_name, f"{split_path}: the split name (attribute 'split')")
    with output_lock(out, "grasp", log):
        remove_stale_temporaries(out)
        comp_ids = completion_ids(completions)
        missing = [s for s in ids if s not in comp_ids]
        info = completions_info(completions)
        fp = _fingerprint(split_path, chosen, info, cfg, chunk_size)
        # a chunk store: each chunk's fingerprint decides resume; only its own files are removed
        store = ChunkStore(out, ".partial", split_name)
        from scdata.jobs import atomic_write_text

        # the one-off decompositions first, one task per object, so chunks only read the cache
        needed = sorted({ids_obj for ids_obj in (s.rpartition("/")[0] for s in ids)} & set(found))
        list(
            parallel_map(
                _decompose_task, [(found[o], cfg.decomposition, cdir) for o in needed], executor
            )
        )
        # one fingerprint rule (scdata.chunks): a chunk covers its samples and their completions
        chunks = plan_chunks(store, n, chunk_size, fp,
                             lambda a, b: [chosen[a:b], chunk_inputs(completions, ids[a:b])],
                             resume)  # fmt: skip

        def task(c: Chunk) -> _Task:
            comp = chunk_completions(completions, ids[c.start : c.start + c.size])
            return _Task(str(split_path.resolve()), split_name, c.start,
                         tuple(chosen[c.start : c.start + c.size]), comp, cfg, found, no_mesh,
                         cdir, store, c.fingerprint)  # fmt: skip

        bar = progress_bar(n, f"grasp {split_name}", progress)
        try:
            done = run_chunks(chunks, task, _run_task,
                              lambda c: _read_chunk(store, c.start, ids[c.start : c.start + c.size]),
                              executor, update=bar.update)  # fmt: skip
        finally:
            bar.close()
        samples: list[dict[str, Any]] = [r for rs, _ in done.results for r in rs]
        trials: list[dict[str, Any]] = [t for _, ts in done.results for t in ts]
        files: dict[str, Path] = {}
        files["samples"] = write_rows_csv(samples, out / "samples.csv", sample_columns(cfg))
        files["trials"] = write_rows_csv(trials, out / "trials.csv", TRIAL_COLUMNS)
        files["missing"] = atomic_write_text(
            out / "missing.txt", "".join(f"{m}\n" for m in missing)
        )
        summary = summarize_grasps(samples, trials, cfg, n_boot)
        bodies = {}
        for o in needed:
            b = object_body(o, found[o].load(), found[o].sha256, cfg.decomposition, cdir)
            bodies[o] = b.record()
        summary["run"] = {
            "label": label,
            "split": split_name,
            "config": cfg.to_dict(),
            "completions": {k: v for k, v in info.items() if k not in ("path", "size", "mtime_ns")},
            "objects": bodies,
            "objects_without_mesh": no_mesh,
            "n_missing": len(missing),
            "frame": "camera frame of each view (OpenCV: x right, y down, z forward), metres",
            "versions": package_versions(VERSIONED_PACKAGES),
        }
        files["summary_json"] = atomic_write_text(
            out / "summary.json", json.dumps(to_jsonable(summary), indent=2, sort_keys=False) + "\n"
        )
        files["summary_md"] = atomic_write_text(out / "summary.md", summary_markdown(summary))
        if figure:
            from scdata.report.grasp_figure import save_grasp_figure

            files["figure"] = save_grasp_figure(
                split_path, completions, samples, trials, cfg, out / "grasps.png", cfg.mesh_points
            )
        store.remove()
        remove_empty_dirs(out, ".partial")
    return GraspRun(split_name, out, samples, trials, summary, files)


__all__ = [
    "FAILURES",
    "RANKINGS",
    "GraspConfig",
    "GraspRun",
    "grasp_sample",
    "grasp_split",
    "sample_columns",
    "summarize_grasps",
]
