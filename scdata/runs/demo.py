"""The demo: the whole job on the built-in objects, in a few minutes on 2 cores.

Render the built-in procedural objects at a subset of the protocol's 726 views (default
``every:12``: 61 views per object), split them, benchmark the built-in adapters (partial,
oracle, mirror, extrude, voxel-fill) on train_views / holdout_views / holdout_models, and write
the report. Every step is resumable: rerunning the command reuses what is there.

``--hypernet-steps N`` (needs torch, ``pip install scdata[model]``) also trains the seed's
hypernetwork (tiny config, the CPU recipe of docs/HYPERNET.md) for N steps on train_views,
and benchmarks its final checkpoint (``last.pt``) as ``hypernet-tiny`` (the published code's
sampler, 20,000 points, the seed's threshold 0.85). A CPU-length run is far from the seed's days
of GPU training: expect it near the ``partial`` baseline on the views it trained on and below it
on new views and objects (docs/HYPERNET.md has the measured table).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

DEMO_ADAPTERS = ("partial", "oracle", "mirror", "extrude", "voxel-fill")
DEFAULT_VIEWS = "every:12"
DEFAULT_LIMIT = 120


class DemoError(ValueError):
    """A step of the demo failed (the message says which and why)."""


@dataclass
class DemoResult:
    """What the demo made: its folder, the bench result, the report's files, the headline
    table (Markdown) and the wall time."""

    out: Path
    bench: Any
    files: dict[str, Path]
    headline: str
    seconds: float


def _stderr(message: str) -> None:
    print(message, file=sys.stderr)


def run_demo(
    out: Path,
    views: str = DEFAULT_VIEWS,
    limit: int | None = DEFAULT_LIMIT,
    renderer: str = "auto",
    seed: int = 0,
    progress: bool = True,
    objects: list[str] | None = None,
    adapters: tuple[str, ...] = DEMO_ADAPTERS,
    split_config: Any = None,
    hypernet_steps: int = 0,
    log: Callable[[str], None] | None = None,
) -> DemoResult:
    """The demo (``objects``: a subset of the built-in names; ``split_config``: a
    :class:`scdata.splits.SplitConfig`, default ``SplitConfig(seed=seed)``; ``hypernet_steps``:
    see the module docstring; ``log``: progress messages, default stderr). Raises
    :class:`DemoError` (a ``ValueError``) when a step fails; ``OSError`` for file trouble."""
    from scdata.adapters.registry import load_adapter
    from scdata.render.pipeline import RenderConfig, builtin_sources, render_objects
    from scdata.report.html import write_report
    from scdata.runs.bench import BenchConfig, headline_table, run_bench
    from scdata.splits.assign import SplitConfig, SplitError
    from scdata.splits.writer import make_splits

    say = log or _stderr

    if hypernet_steps > 0:
        try:  # before rendering: say at once, not minutes later, that torch is missing
            import torch  # noqa: F401
        except ImportError:
            raise DemoError(
                "scdata demo --hypernet-steps needs torch: pip install 'scdata[model]'"
            ) from None
    t0 = time.perf_counter()
    shards, splits, report = out / "shards", out / "splits", out / "report"
    try:
        sources = builtin_sources(objects)
        say(f"[1/3] rendering {len(sources)} built-in objects at views {views!r} into {shards}")
        summary = render_objects(sources, shards, RenderConfig(renderer=renderer, views=views,
                                 seed=seed), progress=progress, log=say)  # fmt: skip
        say(summary.text())
        if summary.failed:
            raise DemoError(f"{len(summary.failed)} object(s) failed to render")
        say(f"[2/3] splitting into {splits}")
        make_splits(shards, splits, split_config or SplitConfig(seed=seed))
        models = [load_adapter(a) for a in adapters]
        if hypernet_steps > 0:
            models.append(_train_hypernet(splits, out / "hypernet", hypernet_steps, seed,
                                          progress, say))  # fmt: skip
        say(
            f"[3/3] benchmarking {', '.join(m.name for m in models)}"
            + (f" on a seeded subset of {limit} samples per split" if limit else "")
        )
        cfg = BenchConfig(limit=limit, seed=seed, progress=progress)
        result = run_bench(models, splits, report, cfg, log=say)
        files = write_report(result, log=say)
    except SplitError as e:
        raise DemoError(str(e)) from e
    return DemoResult(out, result, files, headline_table(files["report_md"].read_text()),
                      time.perf_counter() - t0)  # fmt: skip


def _train_hypernet(
    splits: Path, run_dir: Path, steps: int, seed: int, progress: bool, say: Any
) -> Any:
    """Train (or resume) the tiny hypernetwork with the CPU recipe; its adapter on last.pt.

    last.pt, the fixed-length run, not best.pt: on the demo data the validation BCE picks an
    early, blurry checkpoint (step 430-1505 of 3000) whose occupancy stays below the seed's
    0.85 on some samples, while the final one scores higher on every split (docs/HYPERNET.md).
    Neither choice looks at a test split."""
    from dataclasses import replace

    from scdata.adapters.hypernet.adapter import HypernetAdapter
    from scdata.adapters.hypernet.train import TrainConfig, cpu_recipe, load_checkpoint, train

    cfg = cpu_recipe(steps, batch_size=8, seed=seed, val_every=5, val_max_samples=64)
    last = run_dir / "last.pt"
    done = False
    if last.is_file():
        ck = load_checkpoint(last)
        old = TrainConfig.from_dict(ck["train_config"])
        # what may change on resume (the run's length, how often it is saved) aside
        same = replace(old, epochs=cfg.epochs, max_steps=cfg.max_steps,
                       checkpoint_every_s=cfg.checkpoint_every_s)  # fmt: skip
        if same != cfg:
            raise ValueError(
                f"{run_dir}: holds a hypernet run with another training config "
                "(made by another scdata version?); remove it or use another --out"
            )
        done = int(ck["step"]) >= steps
    if done:
        say(f"[2b] hypernet: {last} already has {steps} steps; reusing it")
    else:
        say(f"[2b] training the tiny hypernetwork for {steps} steps into {run_dir}")
        train(splits, run_dir, cfg, resume=last.is_file(), progress=progress, log=say)
    return HypernetAdapter(last, sampler="code", n_points=20_000)
