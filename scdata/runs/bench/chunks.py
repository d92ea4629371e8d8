"""A bench chunk: complete and score samples (:func:`run_chunk`), save completions
(:func:`save_completion`), and the chunk store of one (adapter, split): its plan and
fingerprints (:func:`plan_run`, :func:`run_fingerprint`, :func:`adapter_identity`) and its
files (:func:`commit_chunk`, :func:`read_chunk`)."""

from __future__ import annotations

import hashlib
import io
import json
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scdata import __version__
from scdata.adapters.base import Adapter, ModelInput, Output
from scdata.adapters.prepare import prepare_input, to_completion
from scdata.adapters.registry import AdapterRef
from scdata.chunks import Chunk, ChunkResults, plan_chunks
from scdata.completion import Completion
from scdata.jobs import (
    ChunkStore,
    atomic_write,
    fingerprint,
    inside,
    rows_to_csv_text,
    safe_component,
    sha256_file,
)
from scdata.mesh import LoadOptions
from scdata.metrics.sample import pool_extras, pooled_results, score_sample, score_sample_extras
from scdata.metrics.schema import ScoreConfig, rows_from_csv_text
from scdata.runs.bench.call import complete_batch
from scdata.runs.bench.config import RUNS_DIR, BenchConfig, RunResult, Timings, read_samples
from scdata.runs.bench.gallery import save_gallery_item
from scdata.splits.reader import Sample, Split


def _failed_row(sample: Sample, reason: str, cfg: ScoreConfig) -> dict[str, Any]:
    row = score_sample(sample, None, cfg)
    row.update(status="failed", reason=f"adapter: {reason}")
    return row


def _score_timed(
    sample: Sample, comp: Completion, cfg: ScoreConfig, gt: Any = None, cache: Any = None
) -> tuple[Any, float]:
    t0 = time.perf_counter()
    row_extras = score_sample_extras(sample, comp, cfg)
    if gt is not None and row_extras[0]["status"] == "ok":  # USN's mesh Jaccard (--gt-meshes)
        from scdata.runs.score import add_mesh_jaccard

        add_mesh_jaccard(row_extras[0], sample, comp, gt, cache, cfg.mesh_method)
    return row_extras, time.perf_counter() - t0


def run_chunk(
    adapter: Adapter,
    name: str,
    split: Split,
    idx: Sequence[int],
    cfg: BenchConfig,
    pool: ThreadPoolExecutor,
    gallery_dir: Path | None = None,
    gallery_idx: frozenset[int] = frozenset(),
    on_batch: Callable[[int], None] | None = None,
    completions_dir: Path | None = None,
    pooled: list[dict[str, Any]] | None = None,
) -> tuple[list[dict[str, Any]], Timings]:
    """Complete and score the samples ``idx`` of ``split``; rows in ``idx`` order.
    ``completions_dir``: also write each completion there (:func:`save_completion`);
    ``pooled``: a list to which the chunk's pooled confidence counts and calibration bins
    (the arrays ``scdata score`` pools per chunk) are appended."""
    t = Timings(n=len(idx))
    t_wall = time.perf_counter()
    sc = cfg.score
    gt, gt_cache = None, {}  # type: ignore[var-annotated]
    if cfg.gt_meshes is not None:
        from scdata.runs.gt_meshes import resolve_gt_meshes

        gt = resolve_gt_meshes(split.path, cfg.gt_meshes, cfg.gt_load)
    slots: list[dict[str, Any] | Future[tuple[Any, float]]] = []
    per_sample_model: list[float] = []
    for b in range(0, len(idx), cfg.batch_size):
        bidx = idx[b : b + cfg.batch_size]
        t0 = time.perf_counter()
        samples = read_samples(split, bidx)
        inputs: list[ModelInput | BaseException] = []
        for s in samples:
            try:
                inputs.append(prepare_input(s, adapter.input_spec, cfg.seed))
            except (Exception, SystemExit) as e:
                inputs.append(e)
        t.prepare_s += time.perf_counter() - t0
        good = [i for i in inputs if isinstance(i, ModelInput)]
        outs: list[Output | BaseException | None] = []
        dt = 0.0
        if good:
            outs, dt = complete_batch(adapter, good, cfg.batch_timeout_s)
        t.model_s += dt
        it = iter(outs)
        t0 = time.perf_counter()
        for s, inp in zip(samples, inputs):
            per_sample_model.append(dt / max(1, len(good)))
            if isinstance(inp, BaseException):
                slots.append(_failed_row(s, f"preparing the input: {inp}", sc))
                continue
            out = next(it)
            if isinstance(out, BaseException):
                slots.append(_failed_row(s, f"{type(out).__name__}: {out}", sc))
                continue
            try:
                comp = to_completion(out, inp, s, cfg.sampler, source=name)  # type: ignore[arg-type]
            except (Exception, SystemExit) as e:  # the sampler calls the model's function
                msg = f"sys.exit({e.code!r}) while converting" if isinstance(e, SystemExit) else e
                slots.append(_failed_row(s, str(msg), sc))
                continue
            if gallery_dir is not None and s.index in gallery_idx:
                save_gallery_item(gallery_dir, s.index, comp, s)
            if completions_dir is not None:
                save_completion(completions_dir, comp)
            slots.append(pool.submit(_score_timed, s, comp, sc, gt, gt_cache))
        t.convert_s += time.perf_counter() - t0
        if on_batch is not None:
            on_batch(len(bidx))
    rows: list[dict[str, Any]] = []
    extras = []
    for slot, ms in zip(slots, per_sample_model):
        if isinstance(slot, Future):
            (row, ex), st = slot.result()
            extras.append(ex)
            t.score_s += st
        else:
            row = slot
        row = {"adapter": name, **row, "split": split.split_name, "model_s": ms}
        rows.append(row)
    t.wall_s = time.perf_counter() - t_wall
    if pooled is not None:
        pooled.append(pool_extras(extras, sc))
    return rows, t


def save_completion(folder: Path, comp: Completion) -> Path:
    """Write one camera-frame completion where ``scdata score`` finds it:
    ``<folder>/<object>/<view id>.npy`` holding points (M, 3), points + confidence (M, 4) or a
    40^3 grid (bool or probability, in its convention), or ``.ply`` for a mesh. Atomic (a
    temporary name, then rename). Read back with ``scdata score SPLIT <folder> --frame camera``
    (grids: ``--grid-convention``)."""
    obj, view = comp.sample_id.split("/", 1)  # names from the split file: checked first
    d = inside(folder, obj)
    view = safe_component(view, "view id")
    d.mkdir(parents=True, exist_ok=True)
    if comp.kind == "mesh" and comp.mesh_vertices is not None:
        import trimesh

        p = d / f"{view}.ply"
        data = trimesh.Trimesh(comp.mesh_vertices, comp.mesh_faces, process=False).export(
            file_type="ply"
        )
        return atomic_write(p, data if isinstance(data, bytes) else str(data).encode())
    if comp.kind == "grid" and comp.grid is not None:
        arr: np.ndarray[Any, Any] = np.asarray(comp.grid)
    else:
        pts = np.asarray(comp.points, np.float32)
        arr = (
            pts
            if comp.confidence is None
            else np.concatenate([pts, np.asarray(comp.confidence, np.float32)[:, None]], 1)
        )
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return atomic_write(d / f"{view}.npy", buf.getvalue())


def adapter_identity(adapter: Adapter | None, ref: AdapterRef | None) -> dict[str, Any]:
    """What a bench result depends on in an adapter: its reference and build arguments (when
    built from an :class:`AdapterRef`), its type and name, the scalar fields (None, bool, int,
    float, str) of a dataclass adapter (the built-in baselines: ``MirrorAdapter(plane="search")``
    is not ``MirrorAdapter()``), and its own ``fingerprint()`` when it defines one (the content
    hash of any file it loads: the hypernet adapter hashes its checkpoint)."""
    d: dict[str, Any] = {}
    if ref is not None:
        d["ref"] = ref.ref
        d["args"] = {k: v for k, v in ref.args}
    if adapter is not None:
        d["type"] = f"{type(adapter).__module__}.{type(adapter).__qualname__}"
        d["name"] = str(getattr(adapter, "name", ""))
        if is_dataclass(adapter) and not isinstance(adapter, type):
            values = {f.name: getattr(adapter, f.name) for f in fields(adapter)}
            d["params"] = {
                k: v
                for k, v in values.items()
                if v is None or isinstance(v, bool | int | float | str)
            }
        fp = getattr(adapter, "fingerprint", None)
        if callable(fp):
            try:
                d["fingerprint"] = str(fp())
            except (Exception, SystemExit) as e:
                raise ValueError(
                    f"adapter {d.get('ref') or d['name']!r}: fingerprint() failed: "
                    f"{type(e).__name__}: {e}"
                ) from e
    return d


def run_fingerprint(identity: Mapping[str, Any], split_sha: str, idx: Sequence[int],
                     cfg: BenchConfig) -> str:  # fmt: skip
    """Everything one (adapter, split) result depends on."""
    return fingerprint(
        "bench",
        __version__,
        identity,
        split_sha,
        hashlib.sha256(np.asarray(idx, np.int64).tobytes()).hexdigest(),
        cfg.score.to_dict(),
        None if cfg.sampler is None else asdict(cfg.sampler),
        cfg.seed,
        cfg.chunk_size,
        # with --gt-meshes: the meshes' load options (their hashes are the split's, checked)
        *(() if cfg.gt_meshes is None else ((cfg.gt_load or LoadOptions()).to_dict(),)),
    )


@dataclass(frozen=True)
class RunPlan:
    """One (adapter, split): its folder, its chunks (:class:`scdata.chunks.Chunk`, with their
    fingerprints) and the run-wide fingerprint ``run_fp``."""

    name: str
    split: str
    path: Path
    idx: list[int]
    store: ChunkStore
    chunks: list[Chunk]
    run_fp: str

    def part(self, c: Chunk) -> list[int]:
        """The sample indices of chunk ``c``."""
        return self.idx[c.start : c.start + c.size]


def plan_run(name: str, split: str, path: Path, idx: list[int], identity: Mapping[str, Any],
             cfg: BenchConfig, out: Path) -> RunPlan:  # fmt: skip
    """``out/runs/<name>/<split>``: chunks keyed by their fingerprints (the run's and the
    chunk's sample indices, :func:`scdata.chunks.plan_chunks`); chunks of another plan (a
    changed selection) are removed, those whose inputs changed are redone."""
    store = ChunkStore(
        out, RUNS_DIR, safe_component(name, "adapter name"), safe_component(split, "split"),
        width=8, clean=("gallery",),
    )  # fmt: skip
    run_fp = run_fingerprint(identity, sha256_file(path), idx, cfg)
    chunks = plan_chunks(store, len(idx), cfg.chunk_size, run_fp, lambda a, b: idx[a:b],
                         cfg.resume)  # fmt: skip
    return RunPlan(name, split, path, idx, store, chunks, run_fp)


def commit_chunk(store: ChunkStore, c0: int, fp: str, rows: list[dict[str, Any]], t: Timings,
                  cols: list[str], pooled: Mapping[str, Any]) -> None:  # fmt: skip
    """The chunk's rows (CSV), timings (JSON) and pooled confidence / calibration arrays (NPZ,
    as ``scdata score`` pools them), committed with its fingerprint."""
    buf = io.BytesIO()
    np.savez(buf, **pooled)
    store.commit(c0, fp, {"json": json.dumps(asdict(t)), "npz": buf.getvalue(),
                          "csv": rows_to_csv_text(rows, cols)})  # fmt: skip


#: One committed chunk: its rows, timings and pooled arrays (:func:`read_chunk`).
ChunkFiles = tuple[list[dict[str, Any]], Timings, dict[str, Any]]


def read_chunk(store: ChunkStore, c0: int, expected: int | None = None) -> ChunkFiles:
    """The rows, timings and pooled arrays of the chunk at ``c0``; ``ValueError`` (or another
    of :data:`scdata.chunks.DAMAGED`) when it is damaged, e.g. not ``expected`` rows."""
    rows = rows_from_csv_text(store.read_text(c0, "csv"))
    if expected is not None and len(rows) != expected:
        raise ValueError(f"{store.path(c0, 'csv')}: {len(rows)} rows, expected {expected}")
    with np.load(io.BytesIO(store.read_bytes(c0, "npz")), allow_pickle=False) as z:
        pooled = {k: z[k] for k in z.files}
    return rows, Timings(**json.loads(store.read_text(c0, "json"))), pooled


def read_plan_chunk(plan: RunPlan, c: Chunk) -> ChunkFiles:
    """:func:`read_chunk` of chunk ``c`` of ``plan``, checked to hold its samples' rows."""
    return read_chunk(plan.store, c.start, c.size)


def run_result(plan: RunPlan, done: ChunkResults[ChunkFiles], cfg: BenchConfig) -> RunResult:
    """The :class:`RunResult` of ``plan`` from its chunks' files (:func:`scdata.chunks.run_chunks`)."""
    rows: list[dict[str, Any]] = []
    total = Timings()
    for r, t, _ in done.results:
        rows.extend(r)
        total.add(t)
    curve, cals = pooled_results([x for _, _, x in done.results], cfg.score)
    return RunResult(plan.name, plan.split, rows, total, len(plan.chunks), done.n_resumed,
                     curve, cals)  # fmt: skip


def saved_completions_dir(cfg: BenchConfig, out: Path, name: str, split: str) -> Path | None:
    """Where the completions of (``name``, ``split``) are saved; None unless
    ``cfg.save_completions``."""
    return inside(out, "completions", name, split) if cfg.save_completions else None
