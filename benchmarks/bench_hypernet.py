"""Throughput of the seed's hypernetwork on this machine's CPUs: training and inference + sampling.

    python benchmarks/bench_hypernet.py [--threads 2] [--configs tiny,paper] [--repeats 3]

Prints, for each configuration: parameters; training samples/s (forward + backward + Adam step on
a batch of partial clouds of 2048 points with 2048 queries each; synthetic inputs, so the split
reader's cost is not included); encoder samples/s (generating the implicit MLPs, no gradient);
sampling samples/s (the seed's Algorithm 1 on one generated function: paper defaults, 1e5
points, 20 iterations, then FPS to 16,384; and the published code's variant, 2e5 start points),
and the ratio paper / tiny of each. Weights are random (seeded): throughput does not depend on
them, except the sampler's FPS, which only runs when more than 16,384 points were kept (noted).

What a GPU would change (not measured here): the encoder and training are dense matmuls,
kNN (cdist + topk) and gathers, all of which run 1-2 orders of magnitude faster on a GPU at
batch 32; the grouper's farthest point sampling runs on the CPU (fpsample) and would become
the bottleneck there (a CUDA FPS op removes it). The sampler's 20 iterations over 1e5 points
of a 3-32-32-1 MLP are ~2e8 multiply-adds with autograd, milliseconds on a GPU; its final FPS
(fpsample, CPU, ~0.1 s) would then dominate.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from statistics import median


def _time(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return median(ts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--configs", default="tiny,paper")
    ap.add_argument("--batch", type=int, default=8, help="training / encoding batch")
    ap.add_argument("--queries", type=int, default=2048)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    import torch

    from scdata.adapters.hypernet.model import Hypernet, count_parameters, get_config, split_params
    from scdata.adapters.sampling import SamplerConfig, sample_implicit

    torch.set_num_threads(args.threads)
    print(
        f"torch {torch.__version__}, {args.threads} threads, batch {args.batch}, {args.queries} queries"
    )
    rows: dict[str, dict[str, float]] = {}
    for name in args.configs.split(","):
        cfg = get_config(name)
        torch.manual_seed(0)
        model = Hypernet(cfg)
        opt = torch.optim.Adam(model.parameters(), lr=1e-4)
        g = torch.Generator().manual_seed(0)
        x = torch.rand(args.batch, cfg.n_input_points, 3, generator=g) - 0.5
        q = torch.rand(args.batch, args.queries, 3, generator=g) - 0.5
        lab = (torch.rand(args.batch, args.queries, generator=g) > 0.5).float()

        def step() -> None:
            loss = torch.nn.functional.binary_cross_entropy_with_logits(model(x, q), lab)  # noqa: B023
            opt.zero_grad()  # noqa: B023
            loss.backward()
            opt.step()  # noqa: B023

        t_train = _time(step, args.repeats)
        model.eval()

        def encode() -> None:
            with torch.no_grad():
                model.generate(x)  # noqa: B023

        t_enc = _time(encode, args.repeats)
        with torch.no_grad():
            fn = split_params(model.generate(x[:1]))[0]
        res = {}
        for label, sc in (("paper", SamplerConfig()), ("code", SamplerConfig.published_code())):
            r = sample_implicit(fn, sc)
            res[label] = (_time(lambda sc=sc: sample_implicit(fn, sc), max(1, args.repeats - 1)), r)  # noqa: B023
        rows[name] = {
            "train": args.batch / t_train,
            "encode": args.batch / t_enc,
            "sample_paper": 1.0 / res["paper"][0],
            "sample_code": 1.0 / res["code"][0],
        }
        print(
            f"{name:6s} params {count_parameters(model):>9,d}  train {rows[name]['train']:7.2f} samples/s  "
            f"encode {rows[name]['encode']:7.2f} samples/s  "
            f"encode+sample(paper) {1.0 / (t_enc / args.batch + res['paper'][0]):6.3f} samples/s "
            f"(kept {res['paper'][1].n_kept_total})  "
            f"encode+sample(code) {1.0 / (t_enc / args.batch + res['code'][0]):6.3f} samples/s "
            f"(kept {res['code'][1].n_kept_total})"
        )
    if "tiny" in rows and "paper" in rows:
        r = {k: rows["tiny"][k] / rows["paper"][k] for k in rows["tiny"]}
        print("tiny / paper throughput: " + ", ".join(f"{k} {v:.2f}x" for k, v in r.items()))


if __name__ == "__main__":
    main()
