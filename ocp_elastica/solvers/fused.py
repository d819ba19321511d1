"""The fused warm re-solve: one CasADi Function per NLP that does the numeric work of a certified warm
re-solve (solvers/warm.py) in a single call, Python doing only the checks.

From (x0, λ0, p) the Function performs up to `steps` Newton steps on the KKT system with the stopping rules
of newton.damped_newton written into the graph (a step is taken while ‖r‖∞ > 1e-12 and is kept where its
full step lowers ‖r‖∞ by the factor 1 − 1e-4; at the round-off floor, ‖r‖∞ < 1e-9, a step that no longer
halves the residual ends the iteration; a failed full step above the floor flags that damping is needed;
every step is a Function.if_else, so a finished iteration costs nothing more), then, at the last iterate, the
certificate's values: Π, the end angles, the chord and the geometry; the companion meshes' points by
certificate._companion_from's three routes (the transferred point, it plus one Newton step, or Newton, chosen
by a Function.conditional on the transferred point's residual, as there) and their quantities' differences Δ1
(and Δ2 with a second coarsening); the round-off moves (|Yᵀ r| + |Y|ᵀ ρ) × scale, Y = K⁻¹ E (E the reported
rows' unit columns, ρ the rows' round-off levels of certificate.residual_roundoff). The linear solves are
CasADi's sparse QR ("qr": evaluated by the virtual machine, code-generated for C code — compiled=True, or the
background compile from the COMPILE_AFTER-th re-solve of an NLP, solvers/ccode.py; measured on
these 11-55-row KKT systems: 5.2 / 29 µs against 4.2 / 40 µs for "lapacklu", which does not code-generate; the
"ldl" plugin does not pivot and fails on the KKT matrix's zero block). Measured (benchmarks/warm_breakdown.py,
interleaved): the fused Function call 67 µs where the lean path's Newton, companions and round-off take 182 µs
(peel, N = 1, d = 8), 245 µs against 442 µs (arm scale, N = 2, d = 8; 500 rounds on a loaded machine).

Python (`attempt`) applies the rules: the KKT check (newton.kkt_tolerances), the interior check, the companions'
acceptance, the estimate's floors and order credit as warm.discretization applies them. Where the ordinary path
would take another route — damping, more Newton steps than the Function does (on the NLP or a companion: the
step count then grows for the next re-solve, up to MAX_STEPS), a companion's Newton not converging, a failed
linear solve, the refined companion before the asymptotic range — `attempt` returns None and warm.py takes the
lean path from the same start: the same answer as without the fused Function. Where it certifies, the answer
agrees with the lean path's to round-off (another linear solver; tests/unit/test_warm_fused.py), not bit for
bit.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np

from ..errors import NoEquilibrium
from ..nlp import NLP, SYMBOLIC, Buffered
from . import ccode
from .ipopt import _check_interior
from .newton import KKT_TOL, _remember

_EPS = float(np.finfo(float).eps)
TOL = 1e-12  # Newton's tolerance (warm.newton's)
STEPS = 2  # Newton steps of a new fused Function (a warm re-solve at a neighbouring parameter: 2)
MAX_STEPS = 6  # steps beyond which a re-solve is left to the lean path
SOLVER = "qr"
CSE_AFTER = 2000  # warm re-solves of an NLP from which its fused Function is rebuilt on CSE'd SX (_sx_kkt;
# measured: 4 % (peel) to 12 % (arm scale) off the call, for a rebuild of ~0.1-0.3 s)
COMPILE_AFTER = 200  # warm re-solves of an NLP from which its fused Function is compiled to C in the background
# (solvers/ccode.py: the same bits; adopted when ready; the ~12-35 ms of code generation and the compiler's
# 1-2.5 s on the other core pay for themselves over a few hundred more re-solves)
CSE_MAX = 100  # KKT rows up to which it is (the CSE's build grows faster than the evaluation it saves)
DECLINES = 4  # consecutive re-solves the fused route hands to the lean path before it pauses ...
PAUSE = 32  # ... for this many re-solves of the NLP (a scene the route never certifies costs little)
_BUILD = threading.Lock()


def _norm(v):
    """‖v‖∞, inf where v holds a NaN or an infinity (as np.max(np.abs(v)) never is finite then)."""
    import casadi as ca

    return ca.if_else(ca.sum1(v * 0) == 0, ca.mmax(ca.fabs(v)), ca.inf)


def _finite(v):
    import casadi as ca

    return ca.sum1(ca.vec(v) * 0) == 0


def _sx_kkt(nlp: NLP, cse: bool = False):
    """(x, λ, p) ↦ (r, K sparse), the NLP's KKT Function expanded to SX (the fastest evaluation); cse: its common
    subexpressions merged (the same operations, fewer: 9370 → 6118 instructions on the arm scale at N = 2, d = 8,
    ~30 % faster, the same bits, but ~0.15-0.3 s to build there: for long sequences, CSE_AFTER); built once per
    NLP."""
    import casadi as ca

    hit = nlp.__dict__.get(("_fused_kkt", cse))
    if hit is None:
        lam = ca.SX.sym("lam", nlp.ng)
        r, K = nlp.kkt(nlp.x, lam, nlp.p)
        hit = ca.Function("fused_kkt", [nlp.x, lam, nlp.p], [r, K], {"cse": cse})
        nlp.__dict__[("_fused_kkt", cse)] = hit
    return hit


def _step_function(kkt, nx: int):
    """One step of damped_newton's full-step rules as a Function, evaluated only while the iteration is active
    (Function.if_else: a finished iteration costs nothing more): (z, r, K, ‖r‖∞, iterations, damping needed,
    active, p) ↦ the same after the step."""
    import casadi as ca

    sp = kkt.sparsity_out(1)
    z, r, K = ca.MX.sym("z", sp.size1()), ca.MX.sym("r", sp.size1()), ca.MX.sym("K", sp)
    norm, it, bad, active = (ca.MX.sym(name) for name in ("norm", "it", "bad", "active"))
    P = ca.MX.sym("p", kkt.size1_in(2))
    args = [z, r, K, norm, it, bad, active, P]
    dz = -ca.solve(K, r, SOLVER)
    fin = _finite(dz)
    zt = z + dz
    rt, Kt = kkt(zt[:nx], zt[nx:], P)
    nt = _norm(rt)
    acc = ca.logic_and(fin, nt < (1 - 1e-4) * norm)
    floor = ca.logic_and(acc, ca.logic_and(norm < 1e-9, nt > 0.5 * norm))
    new = ca.if_else(acc, nt, norm)
    outs = [ca.if_else(acc, zt, z), ca.if_else(acc, rt, r), ca.if_else(acc, Kt, K), new, it + fin,
            ca.logic_or(bad, ca.logic_and(fin, ca.logic_and(ca.logic_not(acc), norm >= 1e-9))),
            ca.logic_and(acc, ca.logic_and(ca.logic_not(floor), new > TOL))]
    taken = ca.Function("fused_step", args, outs)
    kept = ca.Function("fused_kept", args, args[:7])
    return ca.Function.if_else("fused_newton_step", taken, kept)


def _sx_extras(nlp: NLP, cse: bool = False):
    """batch._extras (x, p) ↦ (Π, ends, chord, phase starts, phase lengths, ℓ) (cse: its common subexpressions
    merged); built once per NLP."""
    import casadi as ca

    from .batch import _extras

    hit = nlp.__dict__.get(("_fused_extras", cse))
    if hit is None:
        fn = _extras(nlp)
        args = fn.sx_in()
        hit = nlp.__dict__[("_fused_extras", cse)] = ca.Function("fused_extras", args, fn.call(args), {"cse": cse})
    return hit


def _newton_graph(kkt, Z, P, nx: int, steps: int, first: tuple | None = None) -> dict:
    """damped_newton's full steps in the graph: the last kept iterate, its r, K, ‖r‖∞, the iterations, and
    flags: damping needed (a full step failed above the round-off floor), unfinished (steps ran out)."""
    import casadi as ca

    r, K = kkt(Z[:nx], Z[nx:], P) if first is None else first
    step = _step_function(kkt, nx)
    norm = _norm(r)
    state = [Z, r, K, norm, ca.MX(0), ca.MX(0), norm > TOL]
    for _ in range(steps):
        state = step(state[6], *state, P)
    z, r, K, norm, it, bad, active = state
    return {"z": z, "r": r, "K": K, "norm": norm, "it": it, "bad": bad, "unfinished": active}


def _quantities(k, ext, x, ell, escale):
    """certificate._quantities in the graph: free boundaries/ℓ, end angles, chord/ℓ, Π/escale."""
    import casadi as ca

    parts = [x[i] / ell for i in k.free] + [ext[1], ext[2] / ell, ext[0] / escale]
    return ca.vertcat(*parts)


def _companion_graph(src, dst, x, lam, P, res, steps: int, cse: bool) -> dict:
    """certificate._companion_from in the graph: the transferred point where its ‖r‖∞ (n0) is within
    10 ‖r‖∞ + 1e-13 of the fine one's, one Newton step from it where n0 < 1e-6, else Newton (`steps` steps of
    damped_newton's rules); the point chosen, n0, and the Newton route's ‖r‖∞ and flags."""
    import casadi as ca

    from .batch import _transfer_operator

    T = ca.DM(_transfer_operator(src.nlp, dst.nlp))
    xc = ca.mtimes(T, x)
    z0 = ca.vertcat(xc, lam)
    kkt = _sx_kkt(dst.nlp, cse)
    r0, K0 = kkt(xc, lam, P)
    n0 = _norm(r0)
    sx, sz = ca.MX.sym("x", dst.nx), ca.MX.sym("z", dst.n)
    sr, sK = ca.MX.sym("r", r0.sparsity()), ca.MX.sym("K", K0.sparsity())
    sP = ca.MX.sym("p", P.shape[0])
    g = _newton_graph(kkt, sz, sP, dst.nx, steps, first=(sr, sK))
    flag = ca.logic_or(g["bad"], g["unfinished"])
    args = [sx, sz, sr, sK, sP]
    routes = [ca.Function("fused_as_is", args, [sx, ca.MX(np.nan), ca.MX(0)]),
              ca.Function("fused_one_step", args, [sx - ca.solve(sK, sr, SOLVER)[: dst.nx], ca.MX(np.nan), ca.MX(0)]),
              ca.Function("fused_companion_newton", args, [g["z"][: dst.nx], g["norm"], flag])]
    route = ca.Function.conditional("fused_companion", routes[:2], routes[2])
    which = ca.if_else(n0 <= 10 * res + 1e-13, 0, ca.if_else(n0 < 1e-6, 1, 2))
    chosen, norm, flag = route(which, xc, z0, r0, K0, P)
    return {"x": chosen, "n0": n0, "norm": norm, "bad": flag}


def _estimate_graph(k, g: dict, P, ext: list, steps: int, cse: bool) -> dict:
    """The discretization estimate's companions (one or two coarsenings) and Δ1 (Δ2) in the graph."""
    import casadi as ca

    out: dict[str, Any] = {}
    if k.coarse is None:
        return out
    nx = k.nx
    x, lam = g["z"][:nx], g["z"][nx:]
    ell, escale = ext[5], ca.fmax(1.0, ca.fabs(ext[0]))
    q_fine = _quantities(k, ext, x, ell, escale)
    ck = k.sub(k.coarse)
    c1 = _companion_graph(k, ck, x, lam, P, g["norm"], steps, cse)
    q_coarse = _quantities(ck, _sx_extras(ck.nlp, cse)(c1["x"], P), c1["x"], ell, escale)
    out.update(xc=c1["x"], c1=c1, d1=ca.mmax(ca.fabs(q_fine - q_coarse)))
    if k.nlp.mesh.intervals > 1 and k.coarse.intervals > 1:
        c2k = ck.sub(k.coarse.coarsened())
        c2 = _companion_graph(ck, c2k, c1["x"], lam, P, g["norm"], steps, cse)
        q2 = _quantities(c2k, _sx_extras(c2k.nlp, cse)(c2["x"], P), c2["x"], ell, escale)
        out.update(x2=c2["x"], c2=c2, d2=ca.mmax(ca.fabs(q_coarse - q2)))
    return out


def _roundoff_graph(k, g: dict, ell) -> dict:
    """warm.roundoff's moves in the graph, scaled: (|Yᵀ r| + |Y|ᵀ ρ) × scale, Y = K⁻¹ E (one factorization of
    K), ρ as certificate.residual_roundoff, the scales 1/ℓ (free boundaries), 1 (end angles), 1/max(1, |λ|)."""
    import casadi as ca

    from .batch import _reported

    E = k.reported()[0]
    if not E.shape[1]:
        return {}
    nlp, K, z = k.nlp, g["K"], g["z"]
    Y = ca.solve(K, ca.DM(E), SOLVER)
    zt = ca.fabs(z + ca.DM(nlp.deviation(np.zeros(k.n))))
    count = ca.sum2(K != 0)
    terms = (1.0 + ca.sqrt(count)) * _EPS * ca.mtimes(ca.fabs(K), zt)
    lengths = np.ones(k.n)
    lengths[k.nx:] = 0.0
    lengths[nlp.theta_index] = 0.0
    level = ca.DM.ones(k.n) * _EPS
    rho = ca.if_else(ca.DM(lengths) > 0, level, ca.fmin(terms, level))  # (elementwise)
    lam = z[k.nx:]
    scale = [1.0 / ell if kind == "length" else 1.0 if kind == "angle" else 1.0 / ca.fmax(1.0, ca.fabs(lam[kind]))
             for kind in _reported(nlp)[2]]
    return {"move": (ca.fabs(ca.mtimes(Y.T, g["r"])) + ca.mtimes(ca.fabs(Y).T, rho)) * ca.vertcat(*scale)}


def _scale(k, x, ext):
    """warm.discretization's scale: max(1, |end angles|, |free boundaries and named boundaries| / ℓ)."""
    import casadi as ca

    energy, ends, chord, starts, lengths, ell = ext
    vals = [ca.fabs(x[i]) / ell for i in k.free]
    vals += [ca.fabs(starts[i] + (lengths[i] if end else 0.0)) / ell for i, end in k.boundaries]
    return ca.mmax(ca.vertcat(1.0, ca.fabs(ends), *vals))


_OUT = ("z", "energy", "ends", "chord", "starts", "lengths", "ell", "xc", "x2", "move", "info", "r", "K")
_KEPT = 9  # the parts a Solution keeps (z to x2): copied out of the output together


def build(k, steps: int, csteps: int, estimate: bool, cse: bool = False) -> Buffered:
    """The fused Function of kernel k: (x0, λ0, p) ↦ the parts of _OUT stacked in one vector (`slices` name
    them; absent parts empty); `steps` Newton steps on the NLP, `csteps` on a companion (where its route is
    Newton); info: ‖r‖∞, iterations, damping needed, unfinished, Δ1, Δ2, per companion (n0, its Newton's ‖r‖∞,
    its flag), the estimate's scale, whether z is finite."""
    import casadi as ca

    nlp = k.nlp
    with SYMBOLIC:
        X, L, P = ca.MX.sym("x", k.nx), ca.MX.sym("lam", nlp.ng), ca.MX.sym("p", nlp.p.shape[0])
        g = _newton_graph(_sx_kkt(nlp, cse), ca.vertcat(X, L), P, k.nx, steps)
        x = g["z"][: k.nx]
        ext = _sx_extras(nlp, cse)(x, P)
        est = _estimate_graph(k, g, P, ext, max(csteps, 1), cse) if estimate else {}
        rnd = _roundoff_graph(k, g, ext[5]) if estimate else {}
        nan = ca.MX(np.nan)
        c1, c2 = est.get("c1", {}), est.get("c2", {})
        info = ca.vertcat(g["norm"], g["it"], g["bad"], g["unfinished"], est.get("d1", nan), est.get("d2", nan),
                          *(c.get(key, nan) for c in (c1, c2) for key in ("n0", "norm", "bad")), _scale(k, x, ext),
                          _finite(g["z"]))
        empty = ca.MX(0, 1)
        parts = [g["z"], *ext, est.get("xc", empty), est.get("x2", empty), rnd.get("move", empty), info, g["r"],
                 ca.vec(ca.densify(g["K"]))]
        parts = [ca.densify(ca.vec(o)) for o in parts]
        fn = ca.Function(f"fused_warm_{steps}_{csteps}{'_cse' if cse else ''}", [X, L, P], [ca.vertcat(*parts)])
        if k.compiled:
            fn = ccode.compiled(fn) or fn
        buffered = Buffered(fn)
    buffered.asked = k.compiled  # (a background compile asked for: C code already)
    ends = np.cumsum([0] + [o.numel() for o in parts])
    buffered.slices = {name: slice(a, b) for name, a, b in zip(_OUT, ends[:-1], ends[1:])}
    buffered.kept = int(ends[_KEPT])
    return buffered


def _steps(k) -> list[int]:
    """k's step counts [on the NLP, on a companion]: STEPS each at first, grown where a re-solve needed more."""
    return k.__dict__.setdefault("_fused_steps", [STEPS, STEPS])


def function(k, estimate: bool) -> Buffered:
    """k's fused Function at its current step counts (built once per counts); from the COMPILE_AFTER-th warm
    re-solve of the NLP on, compiled to C in the background (solvers/ccode.py: the same bits) and switched to
    when ready; where background compiles are off or failed, on SX Functions with their common subexpressions
    merged from the CSE_AFTER-th re-solve on (a long sequence: the build pays), up to CSE_MAX KKT rows, on the
    virtual machine (compiled: not rebuilt)."""
    table = k.__dict__.setdefault("_fused", {})
    steps, csteps = _steps(k)
    cse = not k.compiled and k.solves >= CSE_AFTER and k.n <= CSE_MAX and not ccode.usable()  # (C code: the
    # compiler's own CSE)
    key = (steps, csteps if estimate else 0, estimate, cse)
    fn = table.get(key)
    if fn is None:
        with _BUILD:
            fn = table.get(key)
            if fn is None:
                fn = table[key] = build(k, *key)
    if not fn.asked and k.solves >= COMPILE_AFTER:
        fn.asked = True
        fn.adopt(ccode.background(fn.fn))  # (None where background compiles are off: no job)
    return fn


def _grow(k, which: int) -> None:
    counts = _steps(k)
    counts[which] = min(MAX_STEPS, counts[which] + 1)


def tried(k, x0: np.ndarray, lam0: np.ndarray, pv: np.ndarray, values: dict, estimate: bool):
    """`attempt` unless paused: after DECLINES consecutive declines (a route the fused Function does not take,
    e.g. the refined companion, every time) the next PAUSE re-solves of k go to the lean path directly."""
    state = k.__dict__.setdefault("_fused_declines", [0, 0])  # (consecutive declines, paused until k.solves)
    if k.solves < state[1]:
        return None
    got = attempt(k, x0, lam0, pv, values, estimate)
    if got is not None:
        state[0] = 0
        return got
    state[0] += 1
    if state[0] >= DECLINES:
        state[:] = [0, k.solves + PAUSE]
    return None


def attempt(k, x0: np.ndarray, lam0: np.ndarray, pv: np.ndarray, values: dict, estimate: bool):
    """The warm re-solve by k's fused Function: (x, λ, iterations, ‖r‖∞, the extras, the estimate's parts
    (disc, companions, None, round-off, moves) or None) as warm's lean route returns them; None where the lean
    path is to be taken (see the module's docstring). The output's parts are read at the offsets of `_layout`
    (worked out once per Function), the scalars from one list (info)."""
    fn = function(k, estimate)
    flat = fn(x0, lam0, pv)[0]
    lay = k.__dict__.get("_fused_layout")  # (the last Function's layout; the others' in _layout's table)
    if lay is None or lay.fn is not fn:
        lay = k.__dict__["_fused_layout"] = _layout(k, fn)
    info = flat[lay.info].tolist()
    res, iters, bad, unfinished = info[0], info[1], info[2], info[3]
    if bad or unfinished:
        if unfinished:
            _grow(k, 0)
        return None
    kept = flat[: lay.kept].copy()  # (what the Solution keeps: not holding the whole output, K's n² values)
    nx, n = lay.nx, lay.n
    x, lam = kept[:nx], kept[nx:n]
    r, K = flat[lay.r], flat[lay.K].reshape(n, n).T  # (column-major, as nlp.eval_kkt's)
    if not (info[13] and res <= KKT_TOL):  # (else _kkt_ratio's bound ‖r‖∞/KKT_TOL ≤ 1: z finite, every row within)
        from .warm import _kkt_ratio

        if not _kkt_ratio(res, r, K, x, lam) <= 1.0:
            return None
    try:
        _check_interior(k.nlp, values, x)
    except NoEquilibrium:
        return None
    _remember(k.nlp, x, lam, pv, r, K)  # (newton.kkt_at finds it: stability, the sensitivities)
    ext = (kept.item(lay.energy), kept[lay.ends], kept[lay.chord], kept[lay.starts], kept[lay.lengths],
           kept.item(lay.ell))
    if not estimate:
        return x, lam, int(iters), res, ext, None
    disc = discretization(k, res, info, kept[lay.xc], kept[lay.x2], lay)
    if disc is None:
        return None
    cond = roundoff(k, flat[lay.move], lay.names)
    if cond is None:
        return None
    return x, lam, int(iters), res, ext, (disc[0], disc[1], None, *cond)


class _Layout:
    """Where `attempt` reads the parts of a fused Function's output (its `slices`, `kept`: offsets, the scalars'
    indices) and the companions' NLPs discretization reports: worked out once per Function."""

    __slots__ = ("fn", "nx", "n", "kept", "info", "r", "K", "move", "xc", "x2", "ends", "chord", "starts", "lengths",
                 "energy", "ell", "companions", "names")

    def __init__(self, k, fn) -> None:
        sl = fn.slices
        assert sl["z"] == slice(0, k.n), "the fused output starts with z"
        self.fn, self.nx, self.n, self.kept = fn, k.nx, k.n, fn.kept
        for name in ("info", "r", "K", "move", "xc", "x2", "ends", "chord", "starts", "lengths"):
            setattr(self, name, sl[name])
        self.energy, self.ell = sl["energy"].start, sl["ell"].start
        self.companions: tuple | None = None  # (found by companions_of, where the estimate is made)
        self.names = k.reported()[1] if sl["move"].stop > sl["move"].start else None  # (the moves' names)

    def companions_of(self, k) -> tuple:
        """(the companion's NLP, the second companion's NLP or None): k.sub's kernels, kept there."""
        if self.companions is None:
            ck, mesh = k.sub(k.coarse), k.nlp.mesh
            c2 = ck.sub(k.coarse.coarsened()).nlp if mesh.intervals > 1 and k.coarse.intervals > 1 else None
            self.companions = (ck.nlp, c2)
        return self.companions


def _layout(k, fn) -> _Layout:
    """k's _Layout of fn (kept on k, per Function)."""
    table = k.__dict__.get("_fused_layouts")
    if table is None:
        table = k.__dict__["_fused_layouts"] = {}
    hit = table.get(id(fn))
    if hit is None or hit.fn is not fn:
        hit = table[id(fn)] = _Layout(k, fn)
    return hit


def _all_finite(v: np.ndarray) -> bool:
    """Whether every entry of v is finite (a finite sum shows it; where the sum is not, an entrywise check)."""
    return math.isfinite(sum(v.tolist())) or bool(np.isfinite(v).all())


def _accepted(k, c: list, res: float, xc: np.ndarray) -> bool:
    """Whether the companion point of the graph is certificate._companion_from's: c = (n0, the Newton route's
    ‖r‖∞, its flag); the Newton route only where it finished within the graph's steps (else the companion step
    count grows) and converged to ≤ 1e-7 (the lean route's failure otherwise)."""
    n0, norm, flag = c
    if not _all_finite(xc):
        return False
    if n0 <= 10 * res + 1e-13 or n0 < 1e-6:
        return True
    if flag:
        _grow(k, 1)
        return False
    return norm <= 1e-7


def discretization(k, res: float, info: list, xc: np.ndarray, x2: np.ndarray,
                   lay: _Layout | None = None) -> tuple[float, list | None] | None:
    """warm.discretization's rules on the fused Function's companions and differences (info as `build`'s):
    (estimate, the companions solved), None where the lean route differs. lay: the Function's _Layout (its
    companions' NLPs kept)."""
    floor = _EPS * k.nx * info[12]
    if k.coarse is None:
        return float("nan"), None
    if not _accepted(k, info[6:9], res, xc):
        return None
    coarse, second = (lay or _Layout(k, function(k, True))).companions_of(k)
    comps = [(coarse, xc)]
    mesh, d1 = k.nlp.mesh, info[4]
    if mesh.intervals == 1 or d1 <= 1e3 * floor:
        return float(max(d1, floor)), comps
    credit = (mesh.intervals / k.coarse.intervals) ** (k.nlp.transcription.order - 2)
    if k.coarse.intervals > 1:
        if not _accepted(k, info[9:12], res, x2):
            return None
        comps.append((second, x2))
        if info[5] / d1 < credit:
            return None  # before the asymptotic range: the refined companion (the lean route)
    return float(max(d1 / credit, floor)), comps


def roundoff(k, move: np.ndarray, names: list | None = None) -> tuple[float, dict] | None:
    """warm.roundoff's (largest move, moves) from the fused Function's moves; None where one is not finite (the
    lean route: a singular K). names: the reported quantities' (k.reported()'s), where known."""
    if names is None:
        names = k.reported()[1]
    if not names:
        return 0.0, {}
    values = move.tolist()
    if not math.isfinite(sum(values)):
        return None
    return max(values), dict(zip(names, values))
