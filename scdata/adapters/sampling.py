"""The seed's Algorithm 1: sample an implicit occupancy function into a point cloud.

An implicit model gives ``g(x) in [0, 1]`` for a 3-D point ``x`` (in the model's own input frame
and units; the seed's are normalised object coordinates, see ``scdata.grids.Normalization``).
For the seed (hyperpcr), ``g`` is high *on the object's surface*, so the points where it clears a
threshold form the completed surface point cloud (a *solid* occupancy, high inside, makes the
kept points fill the volume instead). PROTOCOL.md section 6 describes two variants; both are
here, every parameter in :class:`SamplerConfig`:

``variant="paper"`` (the paper's Algorithm 1)
    Start from ``n_points`` points drawn from the start distribution (default: isotropic
    Gaussian, standard deviation 0.1, around the origin). For each of ``iterations``
    iterations: keep every point with ``g(x) > threshold`` (kept points accumulate over the
    iterations), then move *all* points by a plain gradient step
    ``x <- x - step * grad_x BCE(g(x), 1) = x + step * grad_x log g(x)``. A plain step moves
    a point by ``step * |grad log g|``, so ``step`` must suit the function's slope (0.1 suits
    the seed's network; a sharp analytic shell needs far less, see the tests).
``variant="code"`` (the published code, ``to_pc``)
    Start from ``code_start_factor * n_points`` (2N) points; each iteration keep the points with
    ``sigmoid(logit) >= threshold``, then one Adam step (``lr = step``, betas (0.9, 0.999),
    eps 1e-8) on the *mean* BCE-with-logits loss against target 1 with respect to the point
    coordinates. At the end draw at most ``n_points`` of the kept points (seeded, without
    replacement). Note: the published ``to_pc`` draws its start points with standard deviation
    1 (``torch.randn(...) * 1``), the paper says 0.1; :meth:`SamplerConfig.published_code`
    gives the code's settings, the default config the paper's.

Both then reduce the kept points to ``fps_points`` (16,384) by farthest point sampling
(``scdata.fps``) when more were kept. In both variants a point is kept where it was
*evaluated*, i.e. before that iteration's step, and the last iteration needs no step (so no
gradient) -- the result is the same as computing and discarding it.

``-grad BCE(g, 1)`` is the same in both variants: BCE(g, 1) = -log g, and BCE-with-logits on
``logit = log(g / (1 - g))`` against 1 is -log sigmoid(logit) = -log g. The ascent direction is
``grad log g = grad g / g = (1 - sigmoid(l)) * grad l``. The variants differ in the optimiser,
the start count, the threshold's strictness (``>`` vs ``>=``) and the final draw.

What ``fn`` can be (:func:`sample_implicit`):

* a torch ``nn.Module`` or a torch callable ``(P, 3) tensor -> (P,) or (P, 1) tensor``:
  gradients by autograd. torch is imported only for this path. A module is put in ``eval()``
  mode while sampling (as the published code does) and restored afterwards; its parameters'
  ``.grad`` are not touched.
* a numpy callable ``f(points (P, 3) float64) -> (P,)`` with ``grad(points) -> (P, 3)``,
  the analytic gradient of the same output;
* a numpy callable alone: central finite differences
  ``(f(x + eps e_i) - f(x - eps e_i)) / (2 eps)``, ``eps = SamplerConfig.fd_eps`` (1e-4, in the
  function's input units; error O(eps^2) for smooth ``f``; raise it for float32 functions,
  whose rounding error grows like 1e-7 / eps). Costs 7 evaluations per point per iteration.

``SamplerConfig.output`` (set from :attr:`scdata.adapters.ImplicitOutput.output`) says whether
``fn`` returns a probability in ``[0, 1]`` (default) or a logit. The step is computed in logit
space either way, as the published code's BCE-with-logits does, with nothing clamped: for a
logit ``l``, ``grad log sigmoid(l) = sigmoid(-l) * grad l``; for a probability ``g`` (whose logit
is ``l = log(g / (1 - g))``, ``grad l = grad g / (g (1 - g))``) the same quantity simplifies to
``grad g / g``, computed in float64. A point far from the shape (a logit of -30: ``g`` about
1e-13) therefore moves as in the published code, where an earlier ``max(g, 1e-7)`` froze every
point below a logit of about -16. Only where ``g`` is exactly 0 (a float32 sigmoid underflows
below a logit of about -103, float64 below about -745) is there no signal and the point stays;
return logits (``output="logit"``) to avoid even that.

All evaluation is chunked (``chunk_size`` points per call; finite differences use
``chunk_size // 7`` centres per call), so memory does not grow with ``n_points``. Start points
come from ``numpy.random.default_rng(seed)`` for every backend, so numpy and torch runs of the
same config start from the same points (:func:`initial_points`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.special import expit

from scdata.fps import DEFAULT_BUCKET_HEIGHT, FPS_METHODS, FpsMethod, farthest_point_sample

Variant = Literal["paper", "code"]
StartDistribution = Literal["gaussian", "uniform"]
OutputKind = Literal["probability", "logit"]
Backend = Literal["auto", "numpy", "torch"]

NumpyFn = Callable[[NDArray[np.float64]], Any]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SamplerConfig:
    """Every parameter of the seed's sampler (defaults: the paper's Algorithm 1).

    Coordinates (start distribution, ``fd_eps``) are in ``fn``'s input frame and units.
    """

    n_points: int = 100_000  #: N: start points ("paper"), or the cap on kept points ("code")
    iterations: int = 20
    threshold: float = 0.85  #: keep where g > threshold ("paper") / g >= threshold ("code")
    step: float = 0.1  #: eta ("paper": gradient step size; "code": Adam learning rate)
    variant: Variant = "paper"
    start: StartDistribution = "gaussian"
    start_std: float = 0.1  #: "gaussian": standard deviation per axis
    start_center: Vec3 = (0.0, 0.0, 0.0)  #: "gaussian": mean
    start_low: Vec3 = (-0.5, -0.5, -0.5)  #: "uniform": box corner
    start_high: Vec3 = (0.5, 0.5, 0.5)  #: "uniform": opposite box corner
    code_start_factor: int = 2  #: "code": start from this many times n_points
    fps_points: int | None = 16_384  #: farthest-point-sample to this many (None: skip FPS)
    fps_method: FpsMethod = "bucket"
    fps_h: int = DEFAULT_BUCKET_HEIGHT
    seed: int = 0  #: start points and the "code" variant's final draw
    output: OutputKind = "probability"  #: what fn returns
    backend: Backend = "auto"
    chunk_size: int = 65_536  #: points per call of fn
    fd_eps: float = 1e-4  #: central finite-difference step (numpy fn without grad)
    adam_betas: tuple[float, float] = (0.9, 0.999)  #: "code" (torch.optim.Adam defaults)
    adam_eps: float = 1e-8  #: "code"
    torch_device: str | None = None  #: None: the module's parameters' device, else "cpu"
    torch_dtype: Literal["float32", "float64"] | None = None  #: None: module's, else float32

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"SamplerConfig.{name}={getattr(self, name)!r}: {why}")

        if self.n_points < 1:
            raise bad("n_points", "must be >= 1")
        if self.iterations < 1:
            raise bad("iterations", "must be >= 1")
        if not 0.0 < self.threshold < 1.0:
            raise bad("threshold", "must be in (0, 1)")
        if not (np.isfinite(self.step) and self.step > 0):
            raise bad("step", "must be a positive number")
        if self.variant not in ("paper", "code"):
            raise bad("variant", "choose 'paper' or 'code'")
        if self.start not in ("gaussian", "uniform"):
            raise bad("start", "choose 'gaussian' or 'uniform'")
        if not self.start_std > 0:
            raise bad("start_std", "must be > 0")
        if len(self.start_center) != 3 or len(self.start_low) != 3 or len(self.start_high) != 3:
            raise ValueError("SamplerConfig: start_center/start_low/start_high need 3 values")
        if not all(lo < hi for lo, hi in zip(self.start_low, self.start_high)):
            raise bad("start_low", f"must be < start_high={self.start_high} on every axis")
        if self.code_start_factor < 1:
            raise bad("code_start_factor", "must be >= 1")
        if self.fps_points is not None and self.fps_points < 1:
            raise bad("fps_points", "must be >= 1 or None")
        if self.fps_method not in FPS_METHODS:
            raise bad("fps_method", f"choose one of {FPS_METHODS}")
        if self.output not in ("probability", "logit"):
            raise bad("output", "choose 'probability' or 'logit'")
        if self.backend not in ("auto", "numpy", "torch"):
            raise bad("backend", "choose 'auto', 'numpy' or 'torch'")
        if self.chunk_size < 7:
            raise bad("chunk_size", "must be >= 7")
        if not self.fd_eps > 0:
            raise bad("fd_eps", "must be > 0")
        if not all(0 <= b < 1 for b in self.adam_betas) or len(self.adam_betas) != 2:
            raise bad("adam_betas", "need two values in [0, 1)")
        if not self.adam_eps > 0:
            raise bad("adam_eps", "must be > 0")

    @classmethod
    def paper(cls, **overrides: Any) -> SamplerConfig:
        """The paper's Algorithm 1 (the defaults), with any field overridden."""
        return cls(**overrides)

    @classmethod
    def published_code(cls, **overrides: Any) -> SamplerConfig:
        """The published ``to_pc``: Adam, 2N start points, start std 1, sigmoid >= threshold."""
        base = cls(variant="code", start_std=1.0)
        return replace(base, **overrides)

    @property
    def n_start(self) -> int:
        """How many points the optimisation moves."""
        return self.n_points * (self.code_start_factor if self.variant == "code" else 1)


@dataclass(frozen=True)
class SampleResult:
    """The sampled point cloud, in ``fn``'s input frame and units.

    ``points`` ``(M, 3)`` float32 and ``confidence`` ``(M,)`` float32 = ``g`` at each returned
    point (evaluated where the point was kept). ``n_kept_total``: kept points over all
    iterations (before the "code" draw and FPS); ``kept_per_iteration`` ``(iterations,)``;
    ``n_selected``: points handed to FPS (after the "code" variant's draw of at most N).
    """

    points: NDArray[np.float32]
    confidence: NDArray[np.float32]
    n_kept_total: int
    kept_per_iteration: NDArray[np.int64]
    n_selected: int
    n_start: int
    config: SamplerConfig = field(repr=False)


class _Evaluator(Protocol):
    def values(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """g(x) in [0, 1], shape (P,)."""
        ...

    def values_and_ascent(
        self, x: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """g(x) (P,) and grad_x log g(x) (P, 3) (= -grad_x BCE(g(x), 1))."""
        ...


def initial_points(config: SamplerConfig) -> NDArray[np.float64]:
    """The ``(config.n_start, 3)`` start points, from ``numpy.random.default_rng(config.seed)``."""
    rng = np.random.default_rng(config.seed)
    return _initial_points(config, rng)


def _initial_points(config: SamplerConfig, rng: np.random.Generator) -> NDArray[np.float64]:
    n = config.n_start
    if config.start == "gaussian":
        return rng.normal(config.start_center, config.start_std, size=(n, 3))
    return rng.uniform(config.start_low, config.start_high, size=(n, 3))


def sample_implicit(
    fn: Any,
    config: SamplerConfig | None = None,
    grad: NumpyFn | None = None,
) -> SampleResult:
    """Run the seed's sampler (see the module docstring) on ``fn``; returns a :class:`SampleResult`.

    ``fn``: a torch module / callable, or a numpy callable ``(P, 3) -> (P,)``; ``grad``: for a
    numpy ``fn``, its analytic gradient ``(P, 3) -> (P, 3)`` (of the probability, or of the
    logit if ``config.output == "logit"``); ``None`` means finite differences (numpy) or
    autograd (torch). ``config.backend="auto"`` picks torch for an ``nn.Module`` or for a
    callable that returns a torch tensor (or fails on numpy input but works on a tensor), numpy
    otherwise; torch is only imported when it is already loaded or ``backend="torch"``.
    """
    cfg = config if config is not None else SamplerConfig()
    evaluator = _make_evaluator(fn, cfg, grad)
    rng = np.random.default_rng(cfg.seed)
    x = _initial_points(cfg, rng)
    n_start = len(x)
    strict = cfg.variant == "paper"
    kept_x: list[NDArray[np.float32]] = []
    kept_g: list[NDArray[np.float32]] = []
    counts = np.zeros(cfg.iterations, dtype=np.int64)
    if cfg.variant == "code":
        m = np.zeros_like(x)
        v = np.zeros_like(x)
    b1, b2 = cfg.adam_betas

    with _module_in_eval(fn):
        for it in range(cfg.iterations):
            last = it == cfg.iterations - 1
            if last:
                g = evaluator.values(x)
            else:
                g, ascent = evaluator.values_and_ascent(x)
            keep = g > cfg.threshold if strict else g >= cfg.threshold
            counts[it] = int(keep.sum())
            kept_x.append(x[keep].astype(np.float32))
            kept_g.append(g[keep].astype(np.float32))
            if last:
                break
            if cfg.variant == "paper":
                x = x + cfg.step * ascent
            else:
                # Adam by hand (torch.optim.Adam's update, bias-corrected, no weight decay):
                # the numpy path has no torch, and one shared loop keeps the backends identical.
                # Loss = mean over the n_start points of BCE-with-logits(logit, 1), so
                # d loss / d x = -grad log g / n_start.
                t = it + 1
                gr = -ascent / n_start
                m = b1 * m + (1.0 - b1) * gr
                v = b2 * v + (1.0 - b2) * gr * gr
                m_hat = m / (1.0 - b1**t)
                v_hat = v / (1.0 - b2**t)
                x = x - cfg.step * m_hat / (np.sqrt(v_hat) + cfg.adam_eps)

    pts = np.concatenate(kept_x) if kept_x else np.zeros((0, 3), np.float32)
    conf = np.concatenate(kept_g) if kept_g else np.zeros(0, np.float32)
    n_kept = len(pts)
    if cfg.variant == "code" and n_kept > cfg.n_points:
        pick = np.sort(rng.choice(n_kept, size=cfg.n_points, replace=False))
        pts, conf = pts[pick], conf[pick]
    n_selected = len(pts)
    if cfg.fps_points is not None and n_selected > cfg.fps_points:
        idx = farthest_point_sample(pts, cfg.fps_points, method=cfg.fps_method, h=cfg.fps_h)
        pts, conf = pts[idx], conf[idx]
    return SampleResult(
        points=np.ascontiguousarray(pts, dtype=np.float32),
        confidence=np.ascontiguousarray(conf, dtype=np.float32),
        n_kept_total=n_kept,
        kept_per_iteration=counts,
        n_selected=n_selected,
        n_start=n_start,
        config=cfg,
    )


# --------------------------------------------------------------------------- backends


def _is_torch_module(fn: Any) -> bool:
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(fn, torch.nn.Module)


def _is_torch_tensor(obj: Any) -> bool:
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(obj, torch.Tensor)


def _make_evaluator(fn: Any, cfg: SamplerConfig, grad: NumpyFn | None) -> _Evaluator:
    if not callable(fn):
        raise TypeError(f"sample_implicit: `fn` must be callable, got {type(fn).__name__}")
    if grad is not None and not callable(grad):
        raise TypeError(f"sample_implicit: `grad` must be callable, got {type(grad).__name__}")
    backend = cfg.backend
    if backend == "auto":
        backend = _detect_backend(fn, grad)
    if backend == "torch":
        if grad is not None:
            raise ValueError(
                "sample_implicit: `grad` is for numpy functions; a torch fn uses autograd"
            )
        return _TorchEvaluator(fn, cfg)
    if _is_torch_module(fn):
        raise ValueError("sample_implicit: backend='numpy' was given a torch nn.Module")
    return _NumpyEvaluator(fn, cfg, grad)


def _detect_backend(fn: Any, grad: NumpyFn | None) -> Backend:
    if _is_torch_module(fn):
        return "torch"
    if grad is not None:
        return "numpy"
    probe = np.zeros((1, 3), dtype=np.float64)
    try:
        out = fn(probe)
    except Exception as exc:
        if "torch" not in sys.modules:
            raise
        import torch

        try:
            out_t = fn(torch.zeros((1, 3), dtype=torch.float32))
        except Exception:
            raise exc from None
        if isinstance(out_t, torch.Tensor):
            return "torch"
        raise
    return "torch" if _is_torch_tensor(out) else "numpy"


class _module_in_eval:
    """Context: a torch module in eval() mode, its training flag restored afterwards."""

    def __init__(self, fn: Any) -> None:
        self.module = fn if _is_torch_module(fn) else None
        self.was_training = False

    def __enter__(self) -> None:
        if self.module is not None:
            self.was_training = bool(self.module.training)
            self.module.eval()

    def __exit__(self, *exc: object) -> None:
        if self.module is not None:
            self.module.train(self.was_training)


def _chunks(n: int, size: int) -> list[slice]:
    return [slice(i, min(i + size, n)) for i in range(0, n, size)]


def _check_output(out: Any, n: int, what: str, output: OutputKind) -> NDArray[np.float64]:
    arr = np.asarray(out, dtype=np.float64)
    if arr.shape not in ((n,), (n, 1)):
        raise ValueError(
            f"sample_implicit: {what} returned shape {arr.shape} for {n} points; "
            f"expected ({n},) or ({n}, 1)"
        )
    arr = arr.reshape(n)
    if not np.isfinite(arr).all():
        raise ValueError(f"sample_implicit: {what} returned non-finite values")
    if output == "probability" and (arr.min() < 0.0 or arr.max() > 1.0):
        raise ValueError(
            f"sample_implicit: {what} returned values outside [0, 1] "
            f"(min {arr.min():.4g}, max {arr.max():.4g}); if fn returns logits set "
            "SamplerConfig(output='logit')"
        )
    return arr


def _to_prob_and_ascent(
    out: NDArray[np.float64], dout: NDArray[np.float64], cfg: SamplerConfig
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(g, grad log g) from fn's output and its gradient (probability or logit)."""
    if cfg.output == "logit":
        # d/dl log sigmoid(l) = sigmoid(-l): exact for every l (1 - sigmoid(l) loses it for l > 37)
        return expit(out), expit(-out)[:, None] * dout
    # grad log g = grad g / g (= sigmoid(-l) grad l at l = logit(g)); g == 0 carries no signal.
    ascent = np.zeros_like(dout)
    pos = out > 0.0
    ascent[pos] = dout[pos] / out[pos, None]
    return out, ascent


class _NumpyEvaluator:
    def __init__(self, fn: NumpyFn, cfg: SamplerConfig, grad: NumpyFn | None) -> None:
        self.fn = fn
        self.cfg = cfg
        self.grad = grad

    def _raw(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return _check_output(self.fn(x), len(x), "fn", self.cfg.output)

    def values(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.empty(len(x))
        for s in _chunks(len(x), self.cfg.chunk_size):
            out[s] = self._raw(x[s])
        return expit(out) if self.cfg.output == "logit" else out

    def values_and_ascent(
        self, x: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        n = len(x)
        out = np.empty(n)
        dout = np.empty((n, 3))
        if self.grad is not None:
            for s in _chunks(n, self.cfg.chunk_size):
                xs = x[s]
                out[s] = self._raw(xs)
                d = np.asarray(self.grad(xs), dtype=np.float64)
                if d.shape != (len(xs), 3):
                    raise ValueError(
                        f"sample_implicit: grad returned shape {d.shape} for {len(xs)} points; "
                        f"expected ({len(xs)}, 3)"
                    )
                if not np.isfinite(d).all():
                    raise ValueError("sample_implicit: grad returned non-finite values")
                dout[s] = d
        else:
            eps = self.cfg.fd_eps
            offsets = np.concatenate([np.zeros((1, 3)), eps * np.eye(3), -eps * np.eye(3)])
            for s in _chunks(n, max(1, self.cfg.chunk_size // 7)):
                xs = x[s]
                # one call on the centre and its 6 neighbours: (7, c, 3) -> (7 c, 3)
                stacked = (xs[None, :, :] + offsets[:, None, :]).reshape(-1, 3)
                v = _check_output(self.fn(stacked), len(stacked), "fn", self.cfg.output)
                v = v.reshape(7, len(xs))
                out[s] = v[0]
                dout[s] = ((v[1:4] - v[4:7]) / (2.0 * eps)).T
        return _to_prob_and_ascent(out, dout, self.cfg)


class _TorchEvaluator:
    def __init__(self, fn: Any, cfg: SamplerConfig) -> None:
        import torch

        self.torch = torch
        self.fn = fn
        self.cfg = cfg
        param = None
        if isinstance(fn, torch.nn.Module):
            param = next(iter(fn.parameters()), None)
        if cfg.torch_device is not None:
            self.device = torch.device(cfg.torch_device)
        else:
            self.device = param.device if param is not None else torch.device("cpu")
        if cfg.torch_dtype is not None:
            self.dtype = getattr(torch, cfg.torch_dtype)
        elif param is not None and param.dtype.is_floating_point:
            self.dtype = param.dtype
        else:
            self.dtype = torch.float32

    def _out(self, xt: Any) -> Any:
        out = self.fn(xt)
        if not isinstance(out, self.torch.Tensor):
            raise TypeError(
                f"sample_implicit: torch fn returned {type(out).__name__}, expected a tensor"
            )
        n = xt.shape[0]
        if tuple(out.shape) not in ((n,), (n, 1)):
            raise ValueError(
                f"sample_implicit: fn returned shape {tuple(out.shape)} for {n} points; "
                f"expected ({n},) or ({n}, 1)"
            )
        return out.reshape(n)

    def values(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        torch = self.torch
        out = np.empty(len(x))
        with torch.no_grad():
            for s in _chunks(len(x), self.cfg.chunk_size):
                xt = torch.as_tensor(x[s], dtype=self.dtype, device=self.device)
                out[s] = self._out(xt).detach().cpu().numpy()
        out = _check_output(out, len(x), "fn", self.cfg.output)
        return expit(out) if self.cfg.output == "logit" else out

    def values_and_ascent(
        self, x: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        torch = self.torch
        n = len(x)
        out = np.empty(n)
        dout = np.empty((n, 3))
        with torch.enable_grad():
            for s in _chunks(n, self.cfg.chunk_size):
                xt = torch.as_tensor(x[s], dtype=self.dtype, device=self.device)
                xt.requires_grad_(True)
                o = self._out(xt)
                # Each point's output depends only on that point, so the gradient of the sum
                # is every point's own gradient; only the input's gradient is computed.
                (d,) = torch.autograd.grad(o.sum(), xt)
                out[s] = o.detach().cpu().numpy()
                dout[s] = d.detach().cpu().numpy()
        out = _check_output(out, n, "fn", self.cfg.output)
        if not np.isfinite(dout).all():
            raise ValueError("sample_implicit: autograd gave non-finite gradients")
        return _to_prob_and_ascent(out, dout, self.cfg)
