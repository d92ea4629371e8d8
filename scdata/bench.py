"""The bench loop: run adapters over splits, score every completion, keep what a report needs.

For each adapter and split (:func:`run_bench`): select the samples (all, or a seeded random
subset of ``limit``), and go through them in chunks of ``chunk_size``; within a chunk, batches
of ``batch_size`` are prepared (:func:`scdata.adapters.prepare.prepare_input`), completed by the
model, checked and turned into camera-frame completions
(:func:`scdata.adapters.prepare.to_completion`), and scored with
:func:`scdata.metrics.scoring.score_sample` (the same rows as ``scdata score``) on a small thread
pool while the model works on the next batch. Each finished chunk is written as
``runs/<adapter>/<split>/chunk_<start>.csv`` (+ ``.json`` with its timings); a rerun with the
same adapter name, split file, sample selection and score config skips finished chunks
(resumable), so an interrupted run loses at most one chunk per (adapter, split).

Bad model output never stops the run: when ``complete`` raises for a batch, the batch is
retried one sample at a time so only the culprit fails; a sample with no output, a wrong
shape, NaN / inf, or a conversion error is recorded with ``status="failed"`` and the reason
(``adapter: ...``) in its row, and counted in the report.

Timings per (adapter, split): ``model_s`` (inside ``complete``), ``convert_s`` (checking and
converting outputs, including the seed's sampler for implicit outputs, which calls the model's
function), ``prepare_s`` (reading samples and preparing inputs), ``score_s`` (summed scoring
time, partly overlapped with the model) and ``wall_s``.

Where it runs. Without an executor (or with one local process) everything happens here: each
adapter is built once in this process and the chunks run one after another, scoring on the
thread pool. With ``executor`` on Dask (``--scheduler`` / ``--local-cluster``) or ``jobs > 1``,
every (adapter, split, chunk) is a task (:func:`scdata.parallel.parallel_map`): the task carries
an :class:`AdapterRef` (registry reference + arguments, never the model), the worker process
builds the adapter on first use and keeps it (:func:`worker_adapter`, one per process and
reference), runs :func:`run_chunk` and writes the chunk's files atomically; this process only
collects them. Adapter *objects* are refused there with a clear error (they hold model state,
often a GPU model that does not pickle or is expensive to ship): give :class:`AdapterRef` objects.
A task lost with a killed worker runs again; its chunk files are written by rename, so nothing
half-written is ever read. Every worker must see the split files and ``out_dir`` at the same
paths, and resolve the adapter reference (same install; file paths are made absolute).

One run per output folder: ``out_dir`` is locked (:func:`scdata.locking.output_lock`) for the
run; a second one raises :class:`~scdata.locking.LockError` naming the holder.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import threading
import time
import zlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from scdata.adapters.base import Adapter, ModelInput, Output
from scdata.adapters.prepare import completion_points, prepare_input, to_completion
from scdata.adapters.registry import load_adapter, unique_names
from scdata.adapters.sampling import SamplerConfig
from scdata.completion import Completion
from scdata.metrics.confidence import Calibration, PrecisionCurve
from scdata.metrics.scoring import (
    ScoreConfig,
    _pool_extras,
    _pooled_results,
    _score,
    atomic_write_text,
    read_rows_csv,
    score_columns,
    score_sample,
    write_rows_csv,
)
from scdata.parallel import ExecutorSpec, dask_client, parallel_map
from scdata.splits.reader import Sample, Split, open_split

DEFAULT_SPLITS = ("train_views", "holdout_views", "holdout_models")
BENCH_FORMAT = "scdata-bench"


@dataclass(frozen=True)
class AdapterRef:
    """An adapter by registry reference (:func:`scdata.adapters.registry.load_adapter`: a built-in
    name, ``package.module:Factory``, ``path/file.py:Factory`` or an entry point) and its build
    arguments: what a worker receives and builds itself. Use :meth:`of` to make one."""

    ref: str
    args: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def of(cls, ref: str, args: Mapping[str, Any] | None = None) -> AdapterRef:
        """``ref`` with ``args`` (sorted); a file path in ``ref`` is made absolute, so that a
        worker in another working directory finds the same file."""
        mod, sep, attr = ref.rpartition(":")
        if sep and mod and (mod.endswith(".py") or "/" in mod or os.sep in mod):
            ref = f"{Path(mod).resolve()}:{attr}"
        return cls(ref, tuple(sorted(dict(args or {}).items())))

    def build(self) -> Adapter:
        return load_adapter(self.ref, dict(self.args))

    def cache_key(self) -> Any:
        key = (self.ref, self.args)
        try:
            hash(key)
        except TypeError:  # unhashable argument values (lists, ...): their repr
            return (self.ref, repr(self.args))
        return key


#: Adapters built in this (worker) process, by :meth:`AdapterRef.cache_key`.
_WORKER_ADAPTERS: dict[Any, Adapter] = {}
_WORKER_LOCK = threading.Lock()


def worker_adapter(ref: AdapterRef) -> Adapter:
    """The adapter ``ref`` in this process: built on first use, then reused (model state is
    loaded once per worker process, not once per chunk)."""
    key = ref.cache_key()
    with _WORKER_LOCK:
        adapter = _WORKER_ADAPTERS.get(key)
        if adapter is None:
            adapter = _WORKER_ADAPTERS[key] = ref.build()
    return adapter


@dataclass(frozen=True)
class BenchConfig:
    """How a bench runs. ``limit``: at most this many samples per split (seeded random subset,
    seed ``seed`` and the split name); ``gallery``: the gallery shows, per model, its
    ``gallery`` best, its median and its ``gallery`` worst samples of the last split by the
    headline Jaccard (:func:`scdata.report.gallery.choose_gallery`; 0: no gallery); their
    completions are made again after scoring (a second, small pass). ``save_completions``:
    write every completion in the layout ``scdata score`` reads
    (``completions/<adapter>/<split>/<object>/<view id>.npy``, camera frame);
    ``score_workers``: threads scoring while the model runs; ``sampler``: the base sampler
    settings for implicit outputs (None: the paper's)."""

    splits: tuple[str, ...] = DEFAULT_SPLITS
    limit: int | None = None
    seed: int = 0
    batch_size: int = 16
    chunk_size: int = 128
    score: ScoreConfig = field(default_factory=ScoreConfig)
    sampler: SamplerConfig | None = None
    gallery: int = 1
    save_completions: bool = False
    score_workers: int = 2
    resume: bool = True
    progress: bool = True

    def __post_init__(self) -> None:
        if not self.splits:
            raise ValueError("BenchConfig: give at least one split")
        if self.limit is not None and self.limit < 1:
            raise ValueError(f"BenchConfig: limit must be >= 1, got {self.limit}")
        if self.batch_size < 1 or self.chunk_size < 1 or self.score_workers < 1:
            raise ValueError("BenchConfig: batch_size, chunk_size, score_workers must be >= 1")
        if self.gallery < 0:
            raise ValueError(f"BenchConfig: gallery must be >= 0, got {self.gallery}")


@dataclass
class Timings:
    n: int = 0
    model_s: float = 0.0
    convert_s: float = 0.0
    prepare_s: float = 0.0
    score_s: float = 0.0
    wall_s: float = 0.0

    def add(self, other: Timings) -> None:
        for k, v in asdict(other).items():
            setattr(self, k, getattr(self, k) + v)

    def per_second(self, what: str) -> float:
        t = float(getattr(self, what))
        return self.n / t if t > 0 else float("nan")


@dataclass
class RunResult:
    """One (adapter, split): its rows, timings, failure count, resume bookkeeping, and the
    pooled precision-vs-confidence curve (completions with per-point confidence) and
    calibrations (probability grids, per convention), as in ``scdata score``."""

    adapter: str
    split: str
    rows: list[dict[str, Any]]
    timings: Timings
    chunks_total: int
    chunks_resumed: int
    confidence_curve: PrecisionCurve | None = None
    calibrations: dict[str, Calibration] = field(default_factory=dict)

    @property
    def n_failed(self) -> int:
        return sum(1 for r in self.rows if r.get("status") != "ok")


@dataclass
class BenchResult:
    out_dir: Path
    config: BenchConfig
    adapters: list[str]
    splits: list[str]
    runs: list[RunResult]
    split_paths: dict[str, Path]
    gallery: dict[str, list[int]]  # split -> sample indices shown (the union over models)
    #: adapter -> its chosen samples (:class:`~scdata.report.gallery.GalleryPick`, sample index)
    gallery_picks: dict[str, list[tuple[Any, int]]] = field(default_factory=dict)
    gallery_metric: str = ""

    @property
    def rows(self) -> list[dict[str, Any]]:
        return [r for run in self.runs for r in run.rows]


def bench_columns(config: ScoreConfig) -> list[str]:
    """The bench's CSV columns: ``adapter``, the scoring columns, ``model_s`` per sample."""
    return ["adapter", *score_columns(config), "model_s"]


def split_file(split_dir: str | os.PathLike[str], split: str) -> Path:
    p = Path(split_dir) / f"{split}.h5"
    if not p.is_file():
        have = sorted(q.stem for q in Path(split_dir).glob("*.h5"))
        raise FileNotFoundError(f"{p}: no split {split!r} in {split_dir} (has {have})")
    return p


def select_indices(n: int, limit: int | None, seed: int, split: str) -> list[int]:
    """All ``n`` indices, or a sorted seeded random subset of ``limit`` (keyed by the split name)."""
    if limit is None or limit >= n:
        return list(range(n))
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(split.encode())])
    return sorted(int(i) for i in rng.choice(n, limit, replace=False))


def _runs(idx: Sequence[int]) -> Iterator[tuple[int, int]]:
    """Contiguous ``(start, count)`` runs of sorted indices."""
    i = 0
    while i < len(idx):
        j = i
        while j + 1 < len(idx) and idx[j + 1] == idx[j] + 1:
            j += 1
        yield idx[i], j - i + 1
        i = j + 1


def read_samples(split: Split, idx: Sequence[int]) -> list[Sample]:
    out: list[Sample] = []
    for start, count in _runs(idx):
        out.extend(split.get_chunk(start, count))
    return out


def _fingerprint(adapter: str, path: Path, idx: Sequence[int], cfg: BenchConfig) -> str:
    st = path.stat()
    d = {
        "adapter": adapter,
        "split": str(path.resolve()),
        "size": st.st_size,
        "mtime_ns": st.st_mtime_ns,
        "indices": hashlib.sha256(np.asarray(idx, np.int64).tobytes()).hexdigest(),
        "score": cfg.score.to_dict(),
        "sampler": None if cfg.sampler is None else asdict(cfg.sampler),
        "seed": cfg.seed,
        "chunk_size": cfg.chunk_size,
    }
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()


def _failed_row(sample: Sample, reason: str, cfg: ScoreConfig) -> dict[str, Any]:
    row = score_sample(sample, None, cfg)
    row.update(status="failed", reason=f"adapter: {reason}")
    return row


def _complete_batch(
    adapter: Adapter, inputs: Sequence[ModelInput]
) -> tuple[list[Output | BaseException | None], float]:
    """Call ``complete``; on an exception or a wrong-length answer, retry one input at a time.
    Returns one output (or the exception / None) per input and the time spent in the model."""
    t0 = time.perf_counter()
    try:
        outs = list(adapter.complete(inputs))
        if len(outs) == len(inputs):
            return list(outs), time.perf_counter() - t0
        bad: BaseException = ValueError(
            f"complete() returned {len(outs)} outputs for {len(inputs)} inputs"
        )
    except Exception as e:
        bad = e
    if len(inputs) == 1:
        return [bad], time.perf_counter() - t0
    res: list[Output | BaseException | None] = []
    for inp in inputs:
        try:
            o = list(adapter.complete([inp]))
            res.append(
                o[0]
                if len(o) == 1
                else ValueError(f"complete() returned {len(o)} outputs for 1 input")
            )
        except Exception as e:
            res.append(e)
    return res, time.perf_counter() - t0


def _score_timed(sample: Sample, comp: Completion, cfg: ScoreConfig) -> tuple[Any, float]:
    t0 = time.perf_counter()
    row_extras = _score(sample, comp, cfg)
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
            except Exception as e:
                inputs.append(e)
        t.prepare_s += time.perf_counter() - t0
        good = [i for i in inputs if isinstance(i, ModelInput)]
        outs: list[Output | BaseException | None] = []
        dt = 0.0
        if good:
            outs, dt = _complete_batch(adapter, good)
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
            except Exception as e:
                slots.append(_failed_row(s, str(e), sc))
                continue
            if gallery_dir is not None and s.index in gallery_idx:
                save_gallery_item(gallery_dir, s.index, comp, s)
            if completions_dir is not None:
                save_completion(completions_dir, comp)
            slots.append(pool.submit(_score_timed, s, comp, sc))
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
        pooled.append(_pool_extras(extras, sc))
    return rows, t


def save_completion(folder: Path, comp: Completion) -> Path:
    """Write one camera-frame completion where ``scdata score`` finds it:
    ``<folder>/<object>/<view id>.npy`` holding points (M, 3), points + confidence (M, 4) or a
    40^3 grid (bool or probability, in its convention), or ``.ply`` for a mesh. Atomic (a
    temporary name, then rename). Read back with ``scdata score SPLIT <folder> --frame camera``
    (grids: ``--grid-convention``)."""
    obj, view = comp.sample_id.split("/", 1)
    d = folder / obj
    d.mkdir(parents=True, exist_ok=True)
    if comp.kind == "mesh" and comp.mesh_vertices is not None:
        import trimesh

        p = d / f"{view}.ply"
        tmp = d / f".{view}.ply.tmp-{os.getpid()}"
        data = trimesh.Trimesh(comp.mesh_vertices, comp.mesh_faces, process=False).export(
            file_type="ply"
        )
        tmp.write_bytes(data if isinstance(data, bytes) else str(data).encode())
    else:
        if comp.kind == "grid" and comp.grid is not None:
            arr: np.ndarray[Any, Any] = np.asarray(comp.grid)
        else:
            pts = np.asarray(comp.points, np.float32)
            arr = (
                pts
                if comp.confidence is None
                else np.concatenate([pts, np.asarray(comp.confidence, np.float32)[:, None]], 1)
            )
        p = d / f"{view}.npy"
        tmp = d / f".{view}.npy.tmp-{os.getpid()}"
        with open(tmp, "wb") as f:
            np.save(f, arr, allow_pickle=False)
    os.replace(tmp, p)
    return p


def save_gallery_item(folder: Path, index: int, comp: Completion, sample: Sample) -> Path:
    """The completion's display points (camera frame) as ``<folder>/<index>.npz``."""
    pts, conf = completion_points(comp, sample)
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / f"{index}.npz"
    tmp = folder / f".{index}.npz.tmp-{os.getpid()}"
    with open(tmp, "wb") as f:
        np.savez(
            f,
            points=pts,
            confidence=conf if conf is not None else np.ones(len(pts), np.float32),
            has_confidence=np.array(conf is not None),
        )
    os.replace(tmp, p)
    return p


def run_bench(
    adapters: Sequence[Adapter | AdapterRef],
    split_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    config: BenchConfig | None = None,
    log: Callable[[str], None] | None = None,
    executor: ExecutorSpec | None = None,
    *,
    lock: bool = True,
) -> BenchResult:
    """Run every adapter over every split of ``config.splits`` under ``split_dir`` (see the
    module docstring); rows and timings in ``out_dir/runs``. Returns a :class:`BenchResult`
    (:func:`scdata.report.html.write_report` turns it into the report).

    ``adapters``: adapter objects or :class:`AdapterRef` (built here when running locally).
    ``executor``: ``None`` / one local process: the chunks run here, as always; Dask or
    ``jobs > 1``: every chunk is a task on a worker that builds the adapter from its
    :class:`AdapterRef` (adapter objects raise ``ValueError`` there). ``lock``: hold the output
    folder's lock for the run (``False``: the caller holds it, e.g. over the report too).
    """
    cfg = config or BenchConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from scdata.locking import output_lock

    held = output_lock(out, "bench", log) if lock else contextlib.nullcontext()
    with held:
        return _bench_locked(adapters, split_dir, out, cfg, log, executor)


def _remote(spec: ExecutorSpec | None) -> bool:
    return spec is not None and (spec.uses_dask or spec.jobs > 1)


def _bench_locked(
    adapters: Sequence[Adapter | AdapterRef],
    split_dir: str | os.PathLike[str],
    out: Path,
    cfg: BenchConfig,
    log: Callable[[str], None] | None,
    executor: ExecutorSpec | None,
) -> BenchResult:
    from tqdm.auto import tqdm

    _remove_temporaries(out, out / "figures", out / "runs")
    remote = _remote(executor)
    if remote:
        objs = [a for a in adapters if not isinstance(a, AdapterRef)]
        if objs:
            bad = ", ".join(repr(str(getattr(a, "name", type(a).__name__))) for a in objs)
            raise ValueError(
                f"adapter {bad}: an adapter object cannot be sent to "
                f"{executor.describe() if executor else 'the workers'} (it holds model state); "
                "pass scdata.bench.AdapterRef.of(ref, args) so that each worker builds its own"
            )
    paths = {s: split_file(split_dir, s) for s in cfg.splits}
    sel: dict[str, list[int]] = {}
    for s, p in paths.items():
        with open_split(p, grids=None) as sp:
            for c in cfg.score.conventions:
                if c not in sp.conventions:
                    raise ValueError(f"{p}: no grid convention {c!r} (has {sp.conventions})")
            sel[s] = select_indices(len(sp), cfg.limit, cfg.seed, s)
    gallery: dict[str, list[int]] = {}  # chosen after scoring: the second pass
    picks: dict[str, list[tuple[Any, int]]] = {}
    total = sum(len(v) for v in sel.values()) * len(adapters)
    bar = tqdm(total=total, unit="sample", desc="bench", disable=not cfg.progress)
    runs: list[RunResult] = []

    def report(r: RunResult) -> None:
        if log is not None:
            log(
                f"{r.adapter} / {r.split}: {len(r.rows)} samples, {r.n_failed} not ok, "
                f"model {r.timings.per_second('model_s'):.1f} samples/s, "
                f"scoring {r.timings.per_second('score_s'):.1f} samples/s"
                + (f" ({r.chunks_resumed} chunks resumed)" if r.chunks_resumed else "")
            )

    try:
        if remote:
            assert executor is not None
            refs = cast(list[AdapterRef], list(adapters))
            names, runs, picks = _bench_tasks(
                refs, paths, sel, cfg, out, gallery, executor, bar.update
            )
            for r in runs:
                report(r)
        else:
            built = [a.build() if isinstance(a, AdapterRef) else a for a in adapters]
            names = unique_names(built)
            with ThreadPoolExecutor(max_workers=cfg.score_workers) as pool:
                for adapter, name in zip(built, names):
                    for s, path in paths.items():
                        bar.set_postfix_str(f"{name} / {s}")
                        runs.append(
                            _run_one(
                                adapter, name, s, path, sel[s], cfg, out, pool, gallery, bar.update
                            )
                        )
                        report(runs[-1])
                picks = gallery_plan(runs, sel, cfg)
                gs = cfg.splits[-1]
                for adapter, name in zip(built, names):
                    d = out / "runs" / name / gs
                    todo = _gallery_todo(d, picks.get(name, []))
                    if todo:
                        with open_split(paths[gs]) as sp:
                            run_chunk(adapter, name, sp, todo, cfg, pool, d / "gallery",
                                      frozenset(todo))  # fmt: skip
    finally:
        bar.close()
    if picks:
        gallery = {cfg.splits[-1]: sorted({i for v in picks.values() for _, i in v})}
    meta = {
        "format": BENCH_FORMAT,
        "adapters": names,
        "splits": list(cfg.splits),
        "split_paths": {s: str(p) for s, p in paths.items()},
        "limit": cfg.limit,
        "seed": cfg.seed,
        "gallery": gallery,
        "gallery_metric": gallery_metric(cfg),
        "gallery_picks": {a: [[p.role, p.sample_id, i] for p, i in v] for a, v in picks.items()},
    }
    atomic_write_text(out / "runs" / "bench.json", json.dumps(meta, indent=2))
    return BenchResult(out, cfg, names, list(cfg.splits), runs, paths, gallery, picks,
                       gallery_metric(cfg))  # fmt: skip


def gallery_metric(cfg: BenchConfig) -> str:
    """The metric that ranks the gallery's samples: surface Jaccard on the hyperpcr grid (the
    seed's table) when scored, else on the first convention."""
    c = "hyperpcr" if "hyperpcr" in cfg.score.conventions else cfg.score.conventions[0]
    return f"jaccard_surface_{c}"


def gallery_plan(
    runs: Sequence[RunResult], sel: Mapping[str, Sequence[int]], cfg: BenchConfig
) -> dict[str, list[tuple[Any, int]]]:
    """Per adapter, its gallery picks on the last split (:func:`scdata.report.gallery.choose_gallery`)
    with their sample indices."""
    from scdata.report.gallery import choose_gallery

    if cfg.gallery < 1:
        return {}
    gs = cfg.splits[-1]
    index: dict[str, int] = {}
    rows: list[dict[str, Any]] = []
    for r in runs:
        if r.split == gs:
            rows.extend(r.rows)
            for i, row in zip(sel[gs], r.rows):
                index[str(row["sample_id"])] = int(i)
    chosen = choose_gallery(rows, gallery_metric(cfg), cfg.gallery, split=gs)
    return {a: [(p, index[p.sample_id]) for p in v] for a, v in chosen.items()}


def _gallery_todo(d: Path, picks: Sequence[tuple[Any, int]]) -> list[int]:
    """The picked indices whose display points are not in ``d/gallery`` yet (a rerun with the
    same fingerprint keeps them; a changed run emptied ``d``)."""
    return sorted({i for _, i in picks if not (d / "gallery" / f"{i}.npz").is_file()})


def _run_dir(
    name: str, split: str, path: Path, idx: list[int], cfg: BenchConfig, out: Path
) -> Path:
    """``out/runs/<name>/<split>``, emptied unless its fingerprint matches (resume)."""
    d = out / "runs" / name / split
    fp = _fingerprint(name, path, idx, cfg)
    meta = d / "meta.json"
    if d.exists():
        old = json.loads(meta.read_text()).get("fingerprint") if meta.is_file() else None
        if not cfg.resume or old != fp:
            import shutil

            shutil.rmtree(d)
    d.mkdir(parents=True, exist_ok=True)
    _remove_temporaries(d, d / "gallery")
    atomic_write_text(meta, json.dumps({"fingerprint": fp, "adapter": name, "split": split}))
    return d


def _remove_temporaries(*folders: Path) -> None:
    """Temporaries (``.<name>.tmp-<pid>``) a killed run left in ``folders``: safe to remove under
    the output lock (no other run writes here)."""
    for f in folders:
        for tmp in f.glob(".*.tmp-*"):
            with contextlib.suppress(OSError):
                tmp.unlink()


def _chunk_files(d: Path, c0: int) -> tuple[Path, Path, Path]:
    return d / f"chunk_{c0:08d}.csv", d / f"chunk_{c0:08d}.json", d / f"chunk_{c0:08d}.npz"


def _chunk_done(d: Path, c0: int) -> bool:
    return all(p.is_file() for p in _chunk_files(d, c0))


def _write_chunk(
    d: Path,
    c0: int,
    rows: list[dict[str, Any]],
    t: Timings,
    cols: list[str],
    pooled: dict[str, Any],
) -> None:
    csv_p, js_p, npz_p = _chunk_files(d, c0)
    atomic_write_text(js_p, json.dumps(asdict(t)))
    tmp = d / f".{npz_p.name}.tmp-{os.getpid()}"
    with open(tmp, "wb") as f:
        np.savez(f, **pooled)
    os.replace(tmp, npz_p)
    write_rows_csv(rows, csv_p, cols)  # written last: the chunk's "done" marker


def _read_chunk(d: Path, c0: int) -> tuple[list[dict[str, Any]], Timings, dict[str, Any]]:
    csv_p, js_p, npz_p = _chunk_files(d, c0)
    with np.load(npz_p, allow_pickle=False) as z:
        pooled = {k: z[k] for k in z.files}
    return read_rows_csv(csv_p), Timings(**json.loads(js_p.read_text())), pooled


def _completions_dir(cfg: BenchConfig, out: Path, name: str, split: str) -> Path | None:
    return out / "completions" / name / split if cfg.save_completions else None


def _run_one(
    adapter: Adapter,
    name: str,
    split: str,
    path: Path,
    idx: list[int],
    cfg: BenchConfig,
    out: Path,
    pool: ThreadPoolExecutor,
    gallery: dict[str, list[int]],
    update: Callable[[int], Any],
) -> RunResult:
    d = _run_dir(name, split, path, idx, cfg, out)
    gdir = d / "gallery"
    gidx = frozenset(gallery.get(split, []))
    cols = bench_columns(cfg.score)
    rows: list[dict[str, Any]] = []
    total = Timings()
    starts = list(range(0, len(idx), cfg.chunk_size))
    resumed = 0
    pooled: list[dict[str, Any]] = []
    cdir = _completions_dir(cfg, out, name, split)
    with open_split(path) as sp:
        for c0 in starts:
            part = idx[c0 : c0 + cfg.chunk_size]
            if _chunk_done(d, c0):
                r, t, x = _read_chunk(d, c0)
                rows.extend(r)
                total.add(t)
                pooled.append(x)
                resumed += 1
                update(len(part))
                continue
            got: list[dict[str, Any]] = []
            r, t = run_chunk(adapter, name, sp, part, cfg, pool, gdir, gidx, on_batch=update,
                             completions_dir=cdir, pooled=got)  # fmt: skip
            _write_chunk(d, c0, r, t, cols, got[0])
            rows.extend(r)
            total.add(t)
            pooled.extend(got)
    curve, cals = _pooled_results(pooled, cfg.score)
    return RunResult(name, split, rows, total, len(starts), resumed, curve, cals)


# -- chunks as tasks on workers (Dask, or local processes) --------------------------------------
@dataclass(frozen=True)
class _ChunkTask:
    adapter: AdapterRef
    name: str
    split: str
    path: str  # the split file, absolute
    idx: tuple[int, ...]
    start: int
    cfg: BenchConfig
    run_dir: str  # absolute
    gallery_idx: frozenset[int]
    completions_dir: str = ""  # absolute; empty: not saved


def _adapter_name(item: tuple[int, AdapterRef]) -> tuple[int, str]:
    """Runs on a worker: build (and keep) the adapter, return its name."""
    i, ref = item
    a = worker_adapter(ref)
    return i, str(a.name).strip() or type(a).__name__


def _run_chunk_task(task: _ChunkTask) -> tuple[str, str, int, int]:
    """Runs on a worker: complete and score one chunk with this process's adapter, write its
    files atomically; returns (adapter, split, start, samples)."""
    adapter = worker_adapter(task.adapter)
    d = Path(task.run_dir)
    got: list[dict[str, Any]] = []
    with (
        open_split(task.path) as sp,
        ThreadPoolExecutor(max_workers=task.cfg.score_workers) as pool,
    ):
        rows, t = run_chunk(
            adapter, task.name, sp, list(task.idx), task.cfg, pool, d / "gallery",
            task.gallery_idx, completions_dir=Path(task.completions_dir)
            if task.completions_dir else None, pooled=got,
        )  # fmt: skip
    _write_chunk(d, task.start, rows, t, bench_columns(task.cfg.score), got[0])
    return task.name, task.split, task.start, len(rows)


def _gallery_task(task: _ChunkTask) -> tuple[str, int]:
    """Runs on a worker: make the completions of ``task.idx`` again and keep their display
    points in ``<run dir>/gallery`` (the gallery's second pass; the scores are not kept)."""
    adapter = worker_adapter(task.adapter)
    with (
        open_split(task.path) as sp,
        ThreadPoolExecutor(max_workers=task.cfg.score_workers) as pool,
    ):
        run_chunk(adapter, task.name, sp, list(task.idx), task.cfg, pool,
                  Path(task.run_dir) / "gallery", frozenset(task.idx))  # fmt: skip
    return task.name, len(task.idx)


@dataclass(frozen=True)
class _Named:
    name: str


@contextlib.contextmanager
def _shared_executor(spec: ExecutorSpec) -> Iterator[ExecutorSpec]:
    """One cluster for the whole bench: a LocalCluster is started once and its address handed
    to every :func:`parallel_map` call, so workers (and their built adapters) persist."""
    if not spec.local_cluster:
        yield spec
        return
    with dask_client(spec) as client:
        yield ExecutorSpec(scheduler=str(client.scheduler.address))


def _bench_tasks(
    refs: list[AdapterRef],
    paths: dict[str, Path],
    sel: dict[str, list[int]],
    cfg: BenchConfig,
    out: Path,
    gallery: dict[str, list[int]],
    executor: ExecutorSpec,
    update: Callable[[int], Any],
) -> tuple[list[str], list[RunResult], dict[str, list[tuple[Any, int]]]]:
    with _shared_executor(executor) as spec:
        raw = dict(parallel_map(_adapter_name, list(enumerate(refs)), spec))
        names = unique_names(cast(list[Adapter], [_Named(raw[i]) for i in range(len(refs))]))
        plan: list[tuple[str, str, Path, list[int]]] = []  # name, split, run dir, chunk starts
        tasks: list[_ChunkTask] = []
        resumed: dict[tuple[str, str], int] = {}
        for ref, name in zip(refs, names):
            for s, path in paths.items():
                idx = sel[s]
                d = _run_dir(name, s, path, idx, cfg, out)
                starts = list(range(0, len(idx), cfg.chunk_size))
                plan.append((name, s, d, starts))
                resumed[name, s] = 0
                for c0 in starts:
                    part = idx[c0 : c0 + cfg.chunk_size]
                    if _chunk_done(d, c0):
                        resumed[name, s] += 1
                        update(len(part))
                        continue
                    cdir = _completions_dir(cfg, out, name, s)
                    tasks.append(
                        _ChunkTask(ref, name, s, str(path.resolve()), tuple(part), c0, cfg,
                                   str(d.resolve()), frozenset(gallery.get(s, [])),
                                   str(cdir.resolve()) if cdir is not None else "")
                    )  # fmt: skip
        for _, _, _, k in parallel_map(_run_chunk_task, tasks, spec):
            update(k)
        runs: list[RunResult] = []
        for name, s, d, starts in plan:
            # every task has finished: temporaries left here are a killed worker's
            _remove_temporaries(d, d / "gallery")
            rows: list[dict[str, Any]] = []
            total = Timings()
            pooled = []
            for c0 in starts:
                r, t, x = _read_chunk(d, c0)
                rows.extend(r)
                total.add(t)
                pooled.append(x)
            curve, cals = _pooled_results(pooled, cfg.score)
            runs.append(RunResult(name, s, rows, total, len(starts), resumed[name, s], curve, cals))
        picks = gallery_plan(runs, sel, cfg)
        gs = cfg.splits[-1]
        gtasks = []
        for ref, name in zip(refs, names):
            d = out / "runs" / name / gs
            todo = _gallery_todo(d, picks.get(name, []))
            if todo:
                gtasks.append(
                    _ChunkTask(ref, name, gs, str(paths[gs].resolve()), tuple(todo), -1, cfg,
                               str(d.resolve()), frozenset(todo))
                )  # fmt: skip
        for _ in parallel_map(_gallery_task, gtasks, spec):
            pass
    return names, runs, picks
