"""``optimize``: the parameters (dotted paths) that make a scene's moiré least visible, within bounds.

1. A coarse sweep: the visibility at the centres of a grid of cells over the bounds (:func:`~wavemoire.sweep`).
2. Starting points: the grid's local minima, lowest first (then the lowest other cells), ``starts`` of them.
3. Refinement from every start at once (vmapped, one step per compiled call, so that every iterate is kept for the
   plots): optimistix BFGS in unbounded coordinates
   ``x = lo + (hi - lo) sigmoid(u)`` (bounds by reparametrisation: every iterate is inside), ``throw=False``: a
   start that fails (a non-finite value, the step limit) is reported by its result code and does not end the batch.
4. A polish of every start in the bounded coordinates themselves (the sigmoid's slope vanishes at a bound, so BFGS
   stalls short of one): an active-set projected Newton method (Bertsekas 1982) in ``y = (x - lo) / (hi - lo)``
   with the Hessian from central differences of the exact gradient (made only where a step is taken: one compiled
   gradient program, no second-order one), a projected Armijo line search, and the first-order optimality residual
   ``max_i |P g_i| / |V|`` (``P g`` the gradient with the components that push against an active bound removed)
   as its stopping rule; it can end on a bound, and says why it stopped.
5. The best polished start is polished once more on a selection of harmonics made at its own parameters
   (:meth:`~wavemoire.Scene.reselected`; the plan, hence the window (and any pupil pixel's spread of the edge), stays the
   starting scene's, so that every stage minimises the same function; the sweep and the refinement share one
   selection made to serve the whole box), to a tolerance scaled to its visibility (the truncation error is absolute: a design 10x less visible needs
   a 10x tighter tolerance for the same relative accuracy; for ``objective="iso"`` the scale is at least the pass
   limit, a ratio of 1, since the error that decides pass or fail is relative to the limit: a design 10x under
   the limit needs no finer selection to be judged; one that does not fit in memory is relaxed towards the
   scene's ``rtol``, with a warning that gives the figure); its visibility and estimated error are reported.

The :class:`Design` keeps the optimum scene, the visibility before and after, every start's result and code, the
coarse landscape and the best start's iterates.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .. import _checks
from ..layers.scene import Scene
from ..moire.selection import ClosedFormTooLarge
from .paths import check_values, parse_path
from .sweep import sweep, widen

__all__ = ["optimize", "Design", "result_name", "projected_newton", "projected_gradient", "difference_hessian"]

OBJECTIVES = ("visibility", "iso")
GRID_BUDGET = 4096
MAX_GRID = 64
ISO_PASS = 1.0
"""The worst ISO ratio at the pass limit: the smallest value the optimum's tolerance is scaled to for ``objective="iso"``."""
LOCAL_RTOL_STEP = 4.0
"""The factor by which the optimum's own tolerance is relaxed (up to the scene's ``rtol``, with a warning) while its
selection does not fit in memory."""


def result_name(code: int) -> str:
    """The name of an optimistix result code (``"successful"``, ``"nonlinear_max_steps_reached"``, ...)."""
    for name, item in optx.RESULTS._name_to_item.items():
        if int(item._value) == int(code):
            return name
    return f"code {int(code)}"


@dataclass(frozen=True)
class Design:
    """The result of :func:`optimize`.

    Attributes:
        scene: the optimum scene (the best start's parameters set in the scene).
        params: the parameter paths; ``bounds`` ``(d, 2)``; ``value`` the optimum ``(d,)``.
        visibility_before, visibility_after: of the scene as given and of the optimum.
        starts: every start's ``x0`` ``(S, d)``, final ``x`` ``(S, d)``, ``visibility`` ``(S,)``, ``result`` (names
            of the optimistix result codes), ``steps`` ``(S,)``.
        best: index of the best start.
        landscape: the coarse sweep: ``axes`` (one array of cell centres per parameter) and ``visibility``.
        trajectory: the best start's iterates ``(k, d)`` in parameter space, from its start (the BFGS iterates,
            then the polish's).
        optimality: the best start's first-order optimality residual (module docstring; ``<= tol`` at a
            constrained stationary point); ``active``: the parameters on a bound there, with ``"lower"`` or
            ``"upper"``; ``stopped``: why the polish stopped. Every start's are in ``starts`` too
            (``"optimality"``, ``"stopped"``). ``error``: the estimated truncation error of ``visibility_after``
            (the optimum's own selection; ``scene.rtol`` says to what tolerance it was made).
        seconds: ``{"sweep", "refine", "polish"}`` wall time.
        objective: ``"visibility"`` or ``"iso"`` (then ``visibility_*``, the landscape and the starts hold the pooled
            ratio of the components' contrasts to the ISO 9241-303 limit, Minkowski ``β = ISO_BETA``: a smooth
            maximum).
        model: the optics optimised (``options["model"]``, default ``"wave"``).
        iso (property): the optimum's ISO 9241-303 judgement (:func:`~wavemoire.moire.visibility.iso_judgement`):
            the worst component's ratio to the limit and whether every component passes.
    """

    scene: object
    params: tuple[str, ...]
    bounds: np.ndarray
    value: np.ndarray
    visibility_before: float
    visibility_after: float
    starts: dict
    best: int
    landscape: dict
    trajectory: np.ndarray
    optimality: float = math.nan
    active: tuple = ()
    stopped: str = ""
    error: float = math.nan
    seconds: dict = field(default_factory=dict)
    objective: str = "visibility"
    model: str = "wave"

    @property
    def iso(self) -> dict:
        """The optimum's ISO 9241-303 judgement (:func:`~wavemoire.moire.visibility.iso_judgement`, under the
        optimised ``model``), computed when first asked for (one more compiled closed form)."""
        cached = self.__dict__.get("_iso")
        if cached is None:
            from ..moire.visibility import iso_judgement

            cached = iso_judgement(self.scene, model=self.model)
            object.__setattr__(self, "_iso", cached)
        return cached

    @property
    def improvement(self) -> float:
        """``visibility_before / visibility_after``."""
        return self.visibility_before / self.visibility_after if self.visibility_after > 0 else math.inf

    def summary(self) -> dict:
        """JSON-ready."""
        return {"params": list(self.params), "bounds": self.bounds.tolist(), "value": self.value.tolist(),
                "visibility_before": self.visibility_before, "visibility_after": self.visibility_after,
                "improvement": self.improvement, "best_start": self.best,
                "starts": {k: (list(v) if k in ("result", "stopped") else np.asarray(v).tolist()) for k, v in self.starts.items()},
                "landscape_minimum": float(np.min(self.landscape["visibility"])), "optimality": self.optimality,
                "active_bounds": [list(a) for a in self.active], "stopped": self.stopped,
                "visibility_error": self.error, "rtol": self.scene.rtol, "seconds": self.seconds,
                "objective": self.objective, "iso": self.iso}


def _check_bounds(fn, params, bounds):
    try:
        b = np.asarray(bounds, float)
    except (TypeError, ValueError):
        raise ValueError(f"{fn}: bounds must be numbers (lo, hi) per parameter; got {bounds!r}") from None
    if b.shape != (len(params), 2):
        raise ValueError(f"{fn}: bounds must hold one (lo, hi) per parameter ({len(params)}); got shape {b.shape}")
    for p, (lo, hi) in zip(params, b):
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"{fn}: bounds for {p!r} must be finite with lo < hi; got ({lo:g}, {hi:g})")
    return b


def _starting_cells(landscape: np.ndarray, count: int) -> list[tuple[int, ...]]:
    """The grid's local minima (no neighbour along any axis lower), lowest first, then the lowest other cells."""
    v = np.where(np.isfinite(landscape), landscape, np.inf)
    minimum = np.ones(v.shape, bool)
    for axis in range(v.ndim):
        for shift in (1, -1):
            neighbour = np.roll(v, shift, axis=axis)
            edge = [slice(None)] * v.ndim
            edge[axis] = 0 if shift == 1 else -1
            neighbour[tuple(edge)] = np.inf
            minimum &= v <= neighbour
    order = np.argsort(v, axis=None, kind="stable")
    flat_min = minimum.ravel()
    chosen = [i for i in order if flat_min[i]][:count]
    chosen += [i for i in order if not flat_min[i]][: count - len(chosen)]
    return [tuple(int(j) for j in np.unravel_index(i, v.shape)) for i in chosen]


def _objective(paths, options, lo, hi):
    from ..moire.visibility import visibility

    def f(u, scene):
        x = lo + (hi - lo) * jax.nn.sigmoid(u)
        s = scene
        for i, p in enumerate(paths):
            s = p.set(s, x[i])
        return visibility(s, **dict(options))

    return f


def _with_aux(paths, options, lo, hi):
    f = _objective(paths, options, lo, hi)
    return lambda u, scene: (f(u, scene), None)


def _terminated(solver, fn, u, scene, state):
    """optimistix's stopping test, with its check that the iterate is finite (as ``optx.minimise`` makes it)."""
    done, result = solver.terminate(fn, u, scene, {}, state, frozenset())
    return done, optx.RESULTS.where(jnp.all(jnp.isfinite(u)), result, optx.RESULTS.nonfinite)._value


@eqx.filter_jit
def _bfgs_start(scene, paths, options, lo, hi, u0, solver):
    """Every start's solver state, and whether it stops already (``(state, done, result code)``, vmapped)."""
    fn = _with_aux(paths, options, lo, hi)

    def one(u):
        state = solver.init(fn, u, scene, {}, jax.ShapeDtypeStruct((), u.dtype), None, frozenset())
        return (state, *_terminated(solver, fn, u, scene, state))

    return eqx.filter_vmap(one)(u0)


@eqx.filter_jit
def _bfgs_step(scene, paths, options, lo, hi, u, state, done, code, solver):
    """One solver step of every start that has not stopped (vmapped; a stopped start is carried unchanged), as
    ``optx.minimise``'s loop takes it: ``(u, state, done, code, stepped)``."""
    fn = _with_aux(paths, options, lo, hi)
    ok = optx.RESULTS.successful._value

    def one(u, state, done, code):
        go = ~done & (code == ok)
        new_u, new_state, _ = solver.step(fn, u, scene, {}, state, frozenset())
        new_done, new_code = _terminated(solver, fn, u, scene, new_state)
        new_arrays, static = eqx.partition(new_state, eqx.is_array)
        old_arrays = eqx.filter(state, eqx.is_array)
        kept = jax.tree.map(lambda a, b: jnp.where(go, a, b), new_arrays, old_arrays)
        return (jnp.where(go, new_u, u), eqx.combine(kept, static), jnp.where(go, new_done, done),
                jnp.where(go, new_code, code), go)

    return eqx.filter_vmap(one)(u, state, done, code)


def _refine(scene, paths, options, lo, hi, u0, solver, max_steps):
    """BFGS from every start at once, one vmapped step per call (the host loops until every start has stopped, or
    ``max_steps``): ``optx.minimise``'s loop with ``throw=False``, but keeping every iterate (for the plots), from
    one compiled step program. Returns ``(result codes, steps, iterates (steps + 1, starts, d))``: the last iterate
    is each start's result."""
    state, done, code = _bfgs_start(scene, paths, options, lo, hi, u0, solver)
    ok = int(optx.RESULTS.successful._value)
    u, path, steps = u0, [np.asarray(u0)], np.zeros(u0.shape[0], int)
    for _ in range(max_steps):
        if not np.any(~np.asarray(done) & (np.asarray(code) == ok)):
            break
        u, state, done, code, stepped = _bfgs_step(scene, paths, options, lo, hi, u, state, done, code, solver)
        steps += np.asarray(stepped)
        path.append(np.asarray(u))
    code, done = np.asarray(code), np.asarray(done)
    code = np.where((code == ok) & ~done, int(optx.RESULTS.nonlinear_max_steps_reached._value), code)
    return code, steps, np.array(path)


OPTIMALITY = 1e-3
"""The polish stops at a first-order optimality residual at or below this."""
POLISH_STEPS = 40


@eqx.filter_jit
def _bounded_value_and_grad(scene, paths, options, lo, hi, y):
    """``V`` and its gradient in the box coordinates ``y = (x - lo) / (hi - lo)`` (one reverse pass)."""
    return jax.value_and_grad(_box_objective(paths, options, lo, hi))(y, scene)


def _bounded_model(scene, paths, options, lo, hi, dtype):
    """``(model, value)`` for :func:`projected_newton` from the one compiled program ``_bounded_value_and_grad``
    (a value-only program would be a second compile of each selection, 2-3 s, for line-search trials of 10-80 ms),
    remembering its last point: an accepted trial is the next iteration's point, and the last the result's."""
    last = {}

    def model(y):
        key = np.asarray(y, float).tobytes()
        if key not in last:
            last.clear()
            last[key] = _bounded_value_and_grad(scene, paths, options, lo, hi, jnp.asarray(y, dtype))
        return last[key]

    return model, lambda y: model(y)[0]


def _box_objective(paths, options, lo, hi):
    from ..moire.visibility import visibility

    def f(y, scene):
        x = lo + (hi - lo) * y
        s = scene
        for i, p in enumerate(paths):
            s = p.set(s, x[i])
        return visibility(s, **dict(options))

    return f


def projected_gradient(y: np.ndarray, grad: np.ndarray, eps: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """The gradient on the box ``[0, 1]^d`` with the components that push against an active bound removed, and
    the active set (``-1`` lower, ``+1`` upper, ``0`` free)."""
    active = np.where((y <= eps) & (grad > 0), -1, np.where((y >= 1 - eps) & (grad < 0), 1, 0))
    return np.where(active != 0, 0.0, grad), active


def difference_hessian(gradient, y: np.ndarray, step: float) -> np.ndarray:
    """The Hessian on the box ``[0, 1]^d`` at ``y`` by central differences of the exact gradient
    (``gradient(y) -> g``), ``2 d`` gradients: column ``j`` from ``y ± step e_j``, kept inside the box (one-sided
    at a bound, over the span actually taken), then symmetrised. The error is ``O(step²)`` inside and ``O(step)``
    on a bound, where only the step's direction depends on it."""
    y = np.asarray(y, float)
    d = y.size
    h = np.empty((d, d))
    for j in range(d):
        up, down = y.copy(), y.copy()
        up[j], down[j] = min(y[j] + step, 1.0), max(y[j] - step, 0.0)
        h[:, j] = (np.asarray(gradient(up), float) - np.asarray(gradient(down), float)) / (up[j] - down[j])
    return 0.5 * (h + h.T)


def projected_newton(model, value, y0, *, hessian=None, step: float = 1e-5, tol: float = OPTIMALITY,
                     steps: int = POLISH_STEPS):
    """Minimise on the box ``[0, 1]^d`` from ``y0`` by an active-set projected Newton method (module docstring).

    ``model(y) -> (v, g)``, ``value(y) -> v`` (host callables); ``hessian(y) -> H``, by default
    :func:`difference_hessian` of ``model``'s gradient with ``step``. The Hessian is only made where a step is
    taken: a start that is already optimal costs one gradient. Returns ``(y, v, residual, active, iterates,
    stopped)``: ``residual = max |P g| / max(|v|, tiny)``, ``active`` as :func:`projected_gradient`, ``stopped``
    one of ``"optimal"``, ``"step limit"``, ``"no descent"``, ``"non-finite"``.
    """
    if hessian is None:
        def hessian(y):
            return difference_hessian(lambda q: model(q)[1], y, step)

    y = np.clip(np.asarray(y0, float), 0.0, 1.0)
    iterates = [y.copy()]
    stopped = "step limit"
    for _ in range(steps + 1):
        v, g = (np.asarray(a, float) for a in model(y))
        if not (np.isfinite(v) and np.all(np.isfinite(g))):
            stopped = "non-finite"
            break
        pg, active = projected_gradient(y, g)
        residual = float(np.max(np.abs(pg)) / max(abs(float(v)), 1e-300)) if pg.size else 0.0
        if residual <= tol:
            stopped = "optimal"
            break
        if len(iterates) > steps:
            break
        free = active == 0
        d = np.zeros_like(y)
        hf = np.asarray(hessian(y), float)[np.ix_(free, free)]
        try:
            if not np.all(np.isfinite(hf)):
                raise np.linalg.LinAlgError("non-finite Hessian")
            np.linalg.cholesky(hf)
            d[free] = -np.linalg.solve(hf, g[free])
        except np.linalg.LinAlgError:  # not convex here: a gradient step scaled by the Hessian's size
            diag = np.abs(np.diag(hf))
            scale = float(np.max(diag[np.isfinite(diag)])) if np.any(np.isfinite(diag)) else 0.0
            d[free] = -g[free] / max(scale, float(np.max(np.abs(g))))
        alpha, moved = 1.0, False
        for _ in range(40):
            trial = np.clip(y + alpha * d, 0.0, 1.0)
            vt = float(value(trial))
            if np.isfinite(vt) and vt <= float(v) + 1e-4 * float(g @ (trial - y)) and np.any(trial != y):
                moved = True
                break
            alpha /= 2
        if not moved:
            stopped = "no descent"
            break
        y = trial
        iterates.append(y.copy())
    pg, active = projected_gradient(y, np.asarray(model(y)[1], float)) if stopped != "optimal" else (pg, active)
    v = float(value(y))
    residual = float(np.max(np.abs(pg)) / max(abs(v), 1e-300)) if pg.size else 0.0
    return y, v, residual, active, np.array(iterates), stopped


def optimize(scene: Scene, params, bounds, *, starts: int = 8, grid: int | None = None, max_steps: int = 64,
             rtol: float = 1e-6, atol: float = 1e-6, options: dict | None = None, progress: bool | None = None,
             objective: str = "visibility") -> Design:
    """Minimise :func:`~wavemoire.visibility` over ``params`` (parameter paths, one number each, e.g.
    ``"layers[0].pattern.pitch[0]"``, ``"layers[0].pattern.angle"``) within ``bounds`` ``[(lo, hi), ...]``
    (module docstring).

    Args:
        starts: starting points refined together.
        grid: cells per parameter of the coarse sweep (default ``GRID_BUDGET ** (1/d)``, at least 3).
        max_steps, rtol, atol: the BFGS limits (in the unbounded coordinates; atol on the visibility).
        options: keyword arguments of :func:`~wavemoire.visibility` (``csf``, ``beta``, ``model``, ...).
        objective: ``"visibility"`` (the CSF-weighted visibility) or ``"iso"`` (the worst ratio of a moiré
            component's contrast to the ISO 9241-303 limit at its angular frequency, as a smooth maximum: ``csf="iso"``
            pooled with ``β = ISO_BETA``; ``options`` may not set ``csf`` or ``beta`` then).
    """
    fn = "optimize"
    from ..moire.iso import ISO_BETA
    from ..moire.visibility import visibility

    _checks.scene(fn, scene)
    if isinstance(params, str):
        params = [params]
    params = list(params)
    if not params:
        raise ValueError(f"{fn}: params: name at least one parameter path")
    if len(set(params)) != len(params):
        raise ValueError(f"{fn}: params: each parameter once; got {params}")
    paths = tuple(parse_path(fn, scene, p, scalar=True) for p in params)
    b = _check_bounds(fn, params, bounds)
    check_values(fn, scene, [(p, np.asarray(lohi)) for p, lohi in zip(paths, b)])  # the constructors' limits
    _checks.positive_int(fn, "starts", starts)
    _checks.positive_int(fn, "max_steps", max_steps)
    d = len(params)
    n = grid if grid is not None else max(3, min(MAX_GRID, int(round(GRID_BUDGET ** (1 / d)))))
    _checks.positive_int(fn, "grid", n, lo=2)
    options = dict(options or {})
    _checks.method(fn, "objective", objective, OBJECTIVES)
    if objective == "iso":
        taken = sorted(set(options) & {"csf", "beta"})
        if taken:
            raise ValueError(f"{fn}: options {taken}: objective='iso' pools the ISO 9241-303 ratios itself (csf='iso', "
                             f"beta={ISO_BETA:g}); leave them out")
        options.update(csf="iso", beta=ISO_BETA)
    options.setdefault("source", "theory")
    if options["source"] != "theory":
        raise ValueError(f"{fn}: options: source must be 'theory' (gradients of the closed-form spectrum); "
                         f"got {options['source']!r}")

    axes = [lo + (np.arange(n) + 0.5) / n * (hi - lo) for lo, hi in b]
    scene = widen(scene, [(p, a) for p, a in zip(paths, axes)])
    before = float(visibility(scene, **options))
    t0 = time.perf_counter()
    landscape = sweep(scene, options=options, progress=progress, **{p.text: a for p, a in zip(paths, axes)})
    t1 = time.perf_counter()
    cells = _starting_cells(landscape, starts)
    x0 = np.array([[axes[i][c[i]] for i in range(d)] for c in cells])
    dtype = np.asarray(scene.distance).dtype
    lo, hi = jnp.asarray(b[:, 0], dtype), jnp.asarray(b[:, 1], dtype)
    u0 = jnp.asarray(np.log((x0 - b[:, 0]) / (b[:, 1] - x0)), dtype)
    solver = optx.BFGS(rtol=rtol, atol=atol)
    opts = tuple(sorted(options.items()))
    codes, steps, path = _refine(scene, paths, opts, lo, hi, u0, solver, max_steps)
    path = 0.5 * (1 + np.tanh(path / 2))  # in the box coordinates: the sigmoid (which cannot overflow so)
    # Each start's value where BFGS left it, by the model its polish then starts from (its first point remembered).
    models = [_bounded_model(scene, paths, opts, lo, hi, dtype) for _ in path[-1]]
    values = np.array([float(value(yj)) if np.all(np.isfinite(yj)) else math.nan  # a non-finite start is reported
                       for (_, value), yj in zip(models, path[-1])])
    t2 = time.perf_counter()
    width = b[:, 1] - b[:, 0]
    x = b[:, 0] + width * path[-1]
    finite = np.where(np.isfinite(values), values, np.inf)
    best = int(np.argmin(finite))
    if not np.isfinite(finite[best]):
        raise ValueError(f"{fn}: every start failed ({[result_name(int(c)) for c in np.asarray(codes)]})")
    # The polish of every start in the box coordinates (it can end on a bound).
    step = float(np.finfo(dtype).eps) ** (1 / 3)  # the central differences' step: their truncation and rounding balanced
    polished = []
    for j in range(len(x)):
        if not np.isfinite(values[j]):
            polished.append((np.clip((x[j] - b[:, 0]) / width, 0, 1), values[j], math.inf, np.zeros(d, int),
                             np.zeros((0, d)), "non-finite"))
            continue
        polished.append(projected_newton(*models[j], path[-1][j], step=step))
    x = np.array([b[:, 0] + width * p[0] for p in polished])
    values = np.array([p[1] for p in polished])
    finite = np.where(np.isfinite(values), values, np.inf)
    best = int(np.argmin(finite))
    trajectory = b[:, 0] + width * path[:steps[best] + 1, best]
    trajectory = np.concatenate([trajectory, b[:, 0] + width * polished[best][4]], axis=0)
    # The best start once more, on a selection made at its own parameters, to a tolerance scaled to its value.
    optimum = scene
    for i, p in enumerate(paths):
        optimum = p.set(optimum, x[best, i])
    scale = max(float(values[best]), ISO_PASS if objective == "iso" else 0.0)
    local_rtol = max(1e-4, min(scene.rtol, scene.rtol * scale / max(before, 1e-300)))
    while True:
        local = optimum.reselected(rtol=local_rtol)
        try:  # the selection is made (and its memory checked) on the first evaluation, before any heavy work
            model, value = _bounded_model(local, paths, opts, lo, hi, dtype)
            final = projected_newton(model, value, (x[best] - b[:, 0]) / width, step=step)
            break
        except ClosedFormTooLarge as err:
            if local_rtol >= scene.rtol:
                raise
            coarser = min(scene.rtol, LOCAL_RTOL_STEP * local_rtol)
            warnings.warn(f"{fn}: the optimum's own selection at rtol {local_rtol:.3g} (the tolerance scaled for it) does not "
                          f"fit ({err}); made at rtol {coarser:.3g} instead: its value's relative error is then "
                          f"about {coarser / local_rtol:.3g} times the scene's rtol", stacklevel=2)
            local_rtol = coarser
    polished[best] = final
    x[best] = b[:, 0] + width * final[0]
    values[best] = final[1]
    trajectory = np.concatenate([trajectory, b[:, 0] + width * final[4]], axis=0)
    t3 = time.perf_counter()
    optimum = local
    for i, p in enumerate(paths):
        optimum = p.set(optimum, x[best, i])
    error = float(visibility(optimum, error=True, **options)[1])  # options' source is "theory" (checked above)
    side = {-1: "lower", 1: "upper"}
    active = tuple((params[i], side[int(a)]) for i, a in enumerate(polished[best][3]) if a != 0)
    return Design(scene=optimum, params=tuple(params), bounds=b, value=x[best], visibility_before=before,
                  visibility_after=float(values[best]),
                  starts={"x0": x0, "x": x, "visibility": values,
                          "result": tuple(result_name(int(c)) for c in np.asarray(codes)),
                          "steps": np.asarray(steps), "optimality": np.array([p[2] for p in polished]),
                          "stopped": tuple(p[5] for p in polished)},
                  best=best, landscape={"axes": axes, "visibility": landscape}, trajectory=trajectory,
                  optimality=float(polished[best][2]), active=active, stopped=polished[best][5], error=error,
                  seconds={"sweep": t1 - t0, "refine": t2 - t1, "polish": t3 - t2}, objective=objective,
                  model=options.get("model", "wave"))
