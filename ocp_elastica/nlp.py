"""Assemble the parametric NLP of a scene on a collocation mesh (CasADi SX, built once).

Variables (formulation/layout.py): the θ nodes of each free phase (n_nodes each, on τ ∈ [0, 1],
as the mesh's transcription lays them out), the free phase lengths, and in positions mode the
pinned lengths and the boundary positions. Parameters: the scene's numeric parameters, in a fixed
order, so a re-solve after a parameter change reuses the NLP. Cost and constraints: built term by
term by the registered builders (formulation/terms.py, builders.py; dead loads through the lever
or the positions strategy, loads.py) — Π from the terms the scene declares and nothing else; g the
clamps, spans, chords, pins and θ-links, whose multipliers are the reactions there. Nothing here
depends on the transcription beyond what the Transcription protocol states (transcription/base.py).

The build is linear in N with a small constant (formulation/intervals.py): the integrals over the free
phases are per-interval SX Functions `map`ped over the intervals, differentiated once on one interval; the
KKT matrix, IPOPT's gradient, constraint Jacobian and Hessian of the Lagrangian (handed to nlpsol, which
derives none of them again) are MX graphs of those maps; a much evaluated Function of a small mesh switches
to its SX expansion (`Buffered`). `structured=False` builds one SX graph of the whole NLP instead (the
reference the tests compare with; also the fall-back where the NLP does not split per interval).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse

from .formulation.intervals import _SHARED, IntervalNLP, NotSeparable, interpolation_rows, interval_sums
from .formulation.layout import geometry, layout
from .formulation.loads import assemble
from .formulation.structure import Structure
from .formulation.terms import needs_positions, tangent_of
from .scene import expr, functions
from .transcription.mesh import Mesh

# CasADi's symbolic layer (SX graphs, building Functions from them) is not thread-safe: every symbolic
# step after construction (the lazily built Functions, the per-thread buffers) holds this lock, and so
# does the NLP cache while it builds. Numeric evaluation runs unlocked, each thread on its own buffers.
SYMBOLIC = threading.RLock()
# IPOPT (and its linear solver) is not safe to run in two threads at once, even on two instances:
# its solves are serialized (the Newton solves, the KKT evaluations and the rest run in parallel).
_IPOPT_LOCK = threading.Lock()


_MISSING = object()  # NLP.kept_bounds: a parameter absent from the values


def _bounds_names(structure) -> tuple[str, ...] | None:
    """The parameter names NLP._bounds reads (those of the rod length, ℓ, and of the free phases' lower and upper
    bounds), None where they are not known (a function of arc length, a `{by = ...}` table)."""
    if structure.scene.functions:
        return None
    texts = [structure.rod[0]] + [getattr(ph, k) for ph in structure.phases if ph.free is not None
                                  for k in ("lower", "upper")]
    names: set[str] = set()
    for text in texts:
        if isinstance(text, str):
            try:
                names |= expr.names(text)
            except (expr.ExpressionError, SyntaxError, ValueError):
                return None
        elif isinstance(text, bool) or not isinstance(text, (int, float)):
            return None
    return tuple(sorted(names))


class NLP:
    """The transcribed problem of one Structure on one Mesh, with its CasADi Functions.

    The terms are built by their registered builders (formulation.terms) on the mesh's
    transcription (transcription.base); this class only assembles and compiles them.
    """

    def __init__(self, structure: Structure, mesh: Mesh, structured: bool = True):
        """structured: assemble the derivatives from per-interval pieces (formulation/intervals.py) where the
        NLP splits so; False: one SX graph of the whole NLP, differentiated as a whole (the reference)."""
        self.structure = structure
        self.mesh = mesh
        st = structure
        self.transcription = mesh.transcription
        # -- the environment of expressions: parameters, choices, length, free boundaries (and s) --
        self.p = ca.SX.sym("p", len(st.numeric))
        env = {name: self.p[i] for i, name in enumerate(st.numeric)}
        env.update(st.structural)  # choice values and unset parameters are visible to expressions too
        ell = expr.evaluate(st.rod[0], env)
        env["length"] = ell if "length" not in env else env["length"]
        env.update(functions.callables(st.scene.functions, env))  # functions of arc length: NAME(s)
        self.ell = ell
        lay = layout(st, self.transcription.n_nodes, needs_positions(st.terms))
        self._adopt(lay)
        env.update(lay.free_syms)
        geo = geometry(st, lay, env, ell)
        self._parts = (lay, geo, env)
        self.intervals: IntervalNLP | None = None
        asm = assemble(st, self.transcription, lay, geo, env, deferred=structured)
        self.theta_turns = asm.turns  # θ_ref of the free phases in quarter turns (formulation.terms.reference_turns)
        f, g, self.g_names = asm.result()
        if structured:
            try:
                self.intervals = IntervalNLP(asm, self.x, self.p, f, g)
            except NotSeparable:  # one SX graph instead
                asm = assemble(st, self.transcription, lay, geo, env)
                f, g, self.g_names = asm.result()
        if self.intervals is None:
            self.f, self.g = f, g
        self.chord_names, self.pin_names = asm.chord_names, asm.pin_names
        self.nx, self.ng = self.x.shape[0], g.shape[0]
        self._functions(asm, env)

    def _adopt(self, lay) -> None:
        """The layout of the unknowns, as attributes (their names are part of the NLP's interface)."""
        self.x = lay.x
        self.theta_slices, self.free_names, self.free_index = lay.theta_slices, lay.free_names, lay.free_index
        self.positions, self.pins, self.pinned_index = lay.positions, lay.pins, lay.pinned_index
        self.aux_slice, self.position_index = lay.aux_slice, lay.position_index

    def _functions(self, asm, env: dict) -> None:
        """The CasADi Functions of the NLP: ends, (Π, g), the chord (geometry, fields and weight on first use)."""
        st, geo = self.structure, asm.geometry
        self._loads = asm.loads
        th_start = asm.boundary_theta(0, "start")
        th_end = asm.boundary_theta(len(st.phases) - 1, "end")
        self.ends = ca.Function("ends", [self.x, self.p], [ca.vertcat(th_start, th_end)])
        self.chord = self._chord_mapped(asm, geo) if self.intervals else ca.Function(
            "chord", [self.x, self.p], [self._chord(asm, geo)])
        if self.intervals is None:
            self.fg = ca.Function("fg", [self.x, self.p], [self.f, self.g])
        else:
            X, P, _ = self._mx
            gr = self.intervals.inline(X, P, 1.0, ca.DM.zeros(self.ng), level=0)
            self.fg = self.intervals.function("fg", [X, P], [gr["f"], gr["g"]])

    @cached_property
    def geometry(self) -> ca.Function:
        """(x, p) ↦ (phase starts, phase lengths, ℓ) (built on first use: an error estimate's companion needs none)."""
        with SYMBOLIC:
            geo = self._parts[1]
            outs = [ca.vertcat(*geo.starts), ca.vertcat(*geo.lengths), geo.ell]
            return ca.Function("geometry", [self.x, self.p], outs)

    @cached_property
    def fields(self) -> ca.Function:
        """(s, x, p) ↦ (lever before the anchor, lever after it, EI(s), κ0(s), s of the anchor): the fields along
        the rod (built on first use: a solve needs none of them)."""
        with SYMBOLIC:
            _, geo, env = self._parts
            _, EI_expr, k0_expr, _, _ = self.structure.rod
            s_sym = ca.SX.sym("s")
            e_env = dict(env, s=s_sym)
            EI_s = expr.evaluate(EI_expr, e_env)
            k0_s = expr.evaluate(k0_expr, e_env) if k0_expr is not None else 0.0
            levers = [ca.vertcat(*self._loads.lever(s_sym, before, geo.ell)) for before in (True, False)]
            return ca.Function("fields", [s_sym, self.x, self.p], [*levers, EI_s, k0_s, geo.s_anchor])

    @cached_property
    def weight(self) -> ca.Function:
        """(x, p) ↦ (q, ĝ): the weight per length and its direction (built on first use)."""
        with SYMBOLIC:
            loads = self._loads
            q = loads.q if loads.q is not None else 0.0
            return ca.Function("weight", [self.x, self.p], [q, ca.vertcat(*loads.g_hat)])

    @cached_property
    def f(self) -> Any:
        """Π as one SX expression of (x, p) (built on first use where the NLP is assembled per interval)."""
        return self._whole()[0]

    @cached_property
    def g(self) -> Any:
        """The constraints g as one SX expression of (x, p) (as `f`)."""
        return self._whole()[1]

    def _whole(self) -> tuple[Any, Any]:
        with SYMBOLIC:
            if "_whole_fg" not in self.__dict__:
                lay, geo, env = self._parts
                self._whole_fg = assemble(self.structure, self.transcription, lay, geo, env).result()[:2]
            return self._whole_fg

    @cached_property
    def _mx(self) -> tuple[Any, Any, Any]:
        """MX symbols (x, p, λ) of the per-interval graphs."""
        return ca.MX.sym("x", self.nx), ca.MX.sym("p", self.p.shape[0]), ca.MX.sym("lam", self.ng)

    def _kkt_graph(self) -> tuple[Any, Any]:
        """(r, K) as MX of the per-interval graphs at (x, λ, p) = self._mx."""
        X, P, LAM = self._mx
        gr = self.intervals.inline(X, P, 1.0, LAM)
        K = ca.blockcat([[gr["hess"], gr["jac"].T], [gr["jac"], ca.MX(self.ng, self.ng)]])
        return ca.vertcat(gr["grad"], gr["g"]), K

    def _chord(self, asm, geo):
        """r(ℓ) − r(0) = ∫ t(θ) ds of the transcribed θ (8 Gauss points per interval of its interpolant,
        exact to round-off for the polynomial θ: the position the Solution reports, as the error estimate
        compares it between meshes)."""
        tau, w = self.transcription.gauss(8)
        V, w = ca.DM(self.transcription.interpolation_matrix(tau).tocsc()), ca.DM(w)
        X, Y = 0.0, 0.0
        for i, ph in enumerate(self.structure.phases):
            L = geo.lengths[i]
            if ph.kind == "free":  # t(θ) from φ = θ − θ_ref (V's rows sum to 1: V θ − θ_ref = V φ)
                c, s = tangent_of(ca.mtimes(V, asm.deviation(self.x[self.theta_slices[ph.name]])), asm.turns)
                X, Y = X + L * ca.dot(w, c), Y + L * ca.dot(w, s)
            else:
                a = asm.angle(i)
                X, Y = X + L * ca.cos(a), Y + L * ca.sin(a)
        return ca.vertcat(X, Y)

    def _chord_mapped(self, asm, geo) -> ca.Function:
        """`_chord` with each free phase's Gauss sums Σ w t(θ) per interval as one mapped Function."""
        tr = self.transcription
        N, d = tr.intervals, tr.degree
        tau, w = tr.gauss(8)
        V = interpolation_rows(tr, tau, 8)
        data = np.vstack([w.reshape(N, 8).T, V.transpose(0, 2, 1).reshape(N, -1).T])
        per = _SHARED.get((self.structure.key(), tr.name, d, "chord", asm.turns), lambda: _chord_interval(asm, d))
        C = ca.SX.sym("C", 2, len(self.structure.phases))
        X, Y = 0.0, 0.0
        for i, ph in enumerate(self.structure.phases):
            L = geo.lengths[i]
            if ph.kind == "free":
                X, Y = X + L * C[0, i], Y + L * C[1, i]
            else:
                a = asm.angle(i)
                X, Y = X + L * ca.cos(a), Y + L * ca.sin(a)
        outer = ca.Function("chord_outer", [self.x, self.p, C], [ca.vertcat(X, Y)])
        Xm, P, _ = self._mx
        sums = [interval_sums(per, Xm, self.theta_slices[ph.name], N, d, data) if ph.kind == "free" else ca.MX.zeros(2)
                for ph in self.structure.phases]
        return self.intervals.function("chord", [Xm, P], [outer(Xm, P, ca.horzcat(*sums))])

    @cached_property
    def theta_index(self) -> np.ndarray:
        """x indices of all θ nodes (they come first in x; the banded block of the KKT matrix)."""
        idx = [np.arange(sl.start, sl.stop) for sl in self.theta_slices.values()]
        return np.concatenate(idx) if idx else np.zeros(0, dtype=int)

    def deviation(self, z: np.ndarray) -> np.ndarray:
        """z (x, or (x, λ), or stacked rows of them) with θ_ref subtracted from the θ nodes: the unknowns as
        the formulation computes with them (the round-off of the residual scales with these)."""
        if not self.theta_turns:
            return z
        out = np.array(z, dtype=float)
        out[..., self.theta_index] -= self.theta_turns * (np.pi / 2)
        return out

    @cached_property
    def eval_ends(self) -> Buffered:
        """(x, p) ↦ (θ(0), θ(ℓ))."""
        return Buffered(self.ends)

    @cached_property
    def eval_chord(self) -> Buffered:
        """(x, p) ↦ r(ℓ) − r(0) as [X, Y] (the energy's quadrature of t(θ))."""
        return Buffered(self.chord, self._expansion(self.chord))

    @cached_property
    def eval_fg(self) -> Buffered:
        """(x, p) ↦ (Π, g)."""
        return Buffered(self.fg, self._expansion(self.fg))

    @cached_property
    def eval_geometry(self) -> Buffered:
        """(x, p) ↦ (phase starts, phase lengths, ℓ) as numpy arrays."""
        return Buffered(self.geometry)

    def evaluate_often(self) -> None:
        """Switch the KKT, (Π, g) and chord evaluations to their SX expansions now (small meshes; a no-op
        elsewhere) instead of after UPGRADE_AFTER evaluations: for a caller about to re-solve often (the
        warm path of solvers/warm.py; ~1-8 ms once per NLP)."""
        for fn in (self._kkt_eval, self.eval_fg, self.eval_chord):
            fn.upgrade_now()

    @cached_property
    def _kkt_eval(self) -> Buffered:
        return Buffered(self.kkt, self._expansion(self.kkt))

    def _expansion(self, fn: ca.Function):
        """For a Function of the per-interval graphs, the SX expansion to switch to once it is evaluated
        often (small meshes; None: keep fn)."""
        if self.intervals is None or not self.intervals.small:
            return None
        return lambda: self.intervals.expanded(fn)

    @cached_property
    def length_p(self) -> Buffered:
        """(x, p) ↦ dℓ/dp (dense, one entry per numeric parameter)."""
        with SYMBOLIC:
            ell = ca.SX(self.ell)
            return Buffered(ca.Function("length_p", [self.x, self.p], [ca.densify(ca.jacobian(ell, self.p))]))

    def depends_on(self, name: str) -> bool:
        """Whether Π or g depends on the numeric parameter `name` (symbolically)."""
        known = self.__dict__.setdefault("_depends_on", {})
        if name not in known:
            j = self.structure.numeric.index(name)
            with SYMBOLIC:
                if self.intervals is not None:
                    known[name] = self.intervals.depends_on(j)
                else:
                    known[name] = bool(ca.depends_on(ca.vertcat(self.f, self.g), self.p[j]))
        return known[name]

    def eval_kkt(self, x: np.ndarray, lam: np.ndarray, pv: np.ndarray) -> tuple[np.ndarray, Any]:
        """KKT residual and matrix (dense ndarray up to 400 rows, else scipy CSC)."""
        r, knz = self._kkt_eval(x, lam, pv)
        sp = self._kkt_eval.sparsity[1]
        n = r.size
        if n <= 400:
            K = np.zeros((n, n))
            K[sp[0], sp[1]] = knz
            return r, K
        return r, scipy.sparse.csc_matrix((knz, sp[2], sp[3]), shape=(n, n))

    @cached_property
    def kkt(self) -> ca.Function:
        """(x, λ, p) ↦ (r, K): KKT residual [∇Π + Jᵀλ; g] and the KKT matrix [[H, Jᵀ], [J, 0]],
        H the Hessian of the Lagrangian Π + λᵀg."""
        with SYMBOLIC:
            if self.intervals is not None:
                X, P, LAM = self._mx
                return self.intervals.function("kkt", [X, LAM, P], list(self._kkt_graph()))
            lam = ca.SX.sym("lam", self.ng)
            H, grad = ca.hessian(self.f + ca.dot(lam, self.g), self.x)
            jac = ca.jacobian(self.g, self.x)
            r = ca.vertcat(grad, self.g)
            K = ca.blockcat([[H, jac.T], [jac, ca.SX(self.ng, self.ng)]])
            return ca.Function("kkt", [self.x, lam, self.p], [r, K])

    @cached_property
    def geometry_jac(self) -> Buffered:
        """(x, p) ↦ (d starts/dx, d lengths/dx), dense, row-major per phase."""
        with SYMBOLIC:
            starts, lengths, _ = self.geometry(self.x, self.p)
            jac = [ca.densify(ca.jacobian(starts, self.x)), ca.densify(ca.jacobian(lengths, self.x))]
            return Buffered(ca.Function("geometry_jac", [self.x, self.p], jac))

    def kkt_matrix(self, x: np.ndarray, lam: np.ndarray, pv: np.ndarray) -> scipy.sparse.csc_matrix:
        """The KKT matrix [[H, Aᵀ], [A, 0]] as a sparse CSC matrix, whatever its size."""
        _, knz = self._kkt_eval(x, lam, pv)
        sp = self._kkt_eval.sparsity[1]
        n = self.nx + self.ng
        return scipy.sparse.csc_matrix((knz, sp[2], sp[3]), shape=(n, n))

    @cached_property
    def kkt_p(self) -> Buffered:
        """(x, λ, p) ↦ ∂r/∂p (dense, column j for the j-th numeric parameter)."""
        with SYMBOLIC:
            if self.intervals is not None and not self.intervals.small:  # (small: the whole SX graph's, below)
                X, P, LAM = self._mx
                gr = self.intervals.graph(X, P, 1.0, LAM, level=1)
                r = ca.vertcat(gr["grad"], gr["g"])
                return Buffered(self.intervals.function("kkt_p", [X, LAM, P], [ca.densify(ca.jacobian(r, P))]))
            lam = ca.SX.sym("lam", self.ng)
            grad = ca.gradient(self.f + ca.dot(lam, self.g), self.x)
            r = ca.vertcat(grad, self.g)
            return Buffered(ca.Function("kkt_p", [self.x, lam, self.p], [ca.densify(ca.jacobian(r, self.p))]))

    @cached_property
    def ipopt(self) -> ca.Function:
        opts = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.tol": 1e-9,
            "ipopt.acceptable_tol": 1e-7,
            "ipopt.max_iter": 500,
        }
        with SYMBOLIC:
            if self.intervals is not None:
                return self._ipopt_structured(opts)
            return ca.nlpsol("ipopt", "ipopt", {"x": self.x, "p": self.p, "f": self.f, "g": self.g}, opts)

    def _ipopt_structured(self, opts: dict) -> ca.Function:
        """nlpsol on the per-interval graphs, handed the gradient, the constraint Jacobian and the
        Hessian of the Lagrangian already built (so that nlpsol derives none of them again)."""
        X, P, _ = self._mx
        LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.ng)
        iv = self.intervals
        g0 = iv.graph(X, P, 1.0, ca.DM.zeros(self.ng), level=1)
        gl = iv.graph(X, P, LF, LG)
        opts = dict(opts,
                    grad_f=iv.function("grad_f", [X, P], [g0["f"], g0["grad"]], (["x", "p"], ["f", "grad_f_x"])),
                    jac_g=iv.function("jac_g", [X, P], [g0["g"], g0["jac"]], (["x", "p"], ["g", "jac_g_x"])),
                    hess_lag=iv.function("hess_lag", [X, P, LF, LG], [ca.triu(gl["hess"])],
                                         (["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])))
        f, g = self.fg(X, P)
        return ca.nlpsol("ipopt", "ipopt", {"x": X, "p": P, "f": f, "g": g}, opts)

    def run_ipopt(self, **args) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """One IPOPT solve (nlpsol arguments) and its stats, serialized across threads: the results as
        flat numpy arrays, and the stats of this very solve (read under the same lock)."""
        solver = self.ipopt
        with _IPOPT_LOCK:
            res = solver(**args)
            stats = dict(solver.stats())
        return {k: np.array(v).ravel() for k, v in res.items()}, stats

    # -- numeric helpers -------------------------------------------------------------------
    def pvec(self, values: dict) -> np.ndarray:
        return np.array([float(values[n]) for n in self.structure.numeric], dtype=float)

    def bounds(self, values: dict) -> tuple[np.ndarray, np.ndarray]:
        """(lbx, ubx): the free lengths' bounds (units of the scene), ±inf elsewhere; kept while the parameters they
        read (the rod length's, the free phases' lower and upper) hold their values (fresh copies returned)."""
        kept = self.kept_bounds(values)
        return kept[0].copy(), kept[1].copy()

    def kept_bounds(self, values: dict) -> tuple:
        """(lbx, ubx, ((free length, its index in x, lower, upper), …)) for these values, as `bounds` (the arrays
        are the kept ones: read them, do not write them). Recomputed where a parameter they read changed."""
        names = self.__dict__.get("_bounds_names", False)
        if names is False:
            names = self._bounds_names = _bounds_names(self.structure)
        items = values.items() if names is None else [(n, values.get(n, _MISSING)) for n in names]
        key = tuple([(k, type(v), v.hex() if type(v) is float else v) for k, v in items])  # (the sign of a zero)
        last = self.__dict__.get("_last_bounds")
        try:
            if last is not None and last[0] == key:
                return last[1]
        except (TypeError, ValueError):  # (a value that does not compare: an array)
            return self._kept(values)
        kept = self._kept(values)
        self._last_bounds = (key, kept)
        return kept

    def _kept(self, values: dict) -> tuple:
        lbx, ubx = self._bounds(values)
        return lbx, ubx, tuple((name, i, float(lbx[i]), float(ubx[i])) for name, i in self.free_index.items())

    def _bounds(self, values: dict) -> tuple[np.ndarray, np.ndarray]:
        ell = float(self.eval_geometry(np.zeros(self.nx), self.pvec(values))[2][0])
        lbx, ubx = np.full(self.nx, -np.inf), np.full(self.nx, np.inf)
        for ph in self.structure.phases:
            if ph.free is not None:
                i = self.free_index[ph.free]
                lbx[i] = float(expr.evaluate(ph.lower, values)) * ell
                ubx[i] = float(expr.evaluate(ph.upper, values)) * ell
        return lbx, ubx

    def default_start(self, values: dict) -> np.ndarray:
        """θ ≡ clamp angle or 0 on free phases (fixed angles at links), free lengths at init·ℓ."""
        pv = self.pvec(values)
        ell = float(self.eval_geometry(np.zeros(self.nx), pv)[2][0])
        x0 = np.zeros(self.nx)
        for ph in self.structure.phases:
            if ph.free is not None:
                x0[self.free_index[ph.free]] = float(expr.evaluate(ph.init, values)) * ell
        for i, ph in enumerate(self.structure.phases):
            if ph.name in self.pinned_index:  # the distance between its pins
                a, b = (np.array([float(expr.evaluate(c, values)) for c in self.pins[k].value]) for k in (i, i + 1))
                x0[self.pinned_index[ph.name]] = float(np.hypot(*(b - a)))
        starts, lengths, _ = self.eval_geometry(x0, pv)
        env = {k: v for k, v in values.items()}
        for i, ph in enumerate(self.structure.phases):
            if ph.kind == "free" and ph.guess is not None:
                s = starts[i] + lengths[i] * self.mesh.node_tau()
                x0[self.theta_slices[ph.name]] = [float(expr.evaluate(ph.guess, dict(env, s=float(si)))) for si in s]
        return x0


def _chord_interval(asm, d: int) -> ca.Function:
    """(θ_k, [w_q; V_k]) ↦ Σ_q w_q t(θ(τ_q)) on one interval of degree d (the same for every mesh of a structure)."""
    th, dat = ca.SX.sym("th", d + 1), ca.SX.sym("dat", 8 + 8 * (d + 1))
    c, s = tangent_of(ca.mtimes(ca.reshape(dat[8:], 8, d + 1), asm.deviation(th)), asm.turns)
    return ca.Function("chord_k", [th, dat], [ca.vertcat(ca.dot(dat[:8], c), ca.dot(dat[:8], s))])


UPGRADE_AFTER = 1000  # evaluations after which a Buffered switches to its faster (expanded) Function


class Buffered:
    """Evaluate a CasADi Function through its buffer interface (numpy in, numpy out).

    Each thread evaluates on its own buffers (created on its first call), so threads sharing a
    cached NLP do not overwrite each other's arguments or results. upgrade: a builder of an equivalent,
    faster Function (the SX expansion of an MX graph), switched to after UPGRADE_AFTER evaluations: a
    cheap build for a first solve, the faster evaluation for a long warm sequence."""

    def __init__(self, fn: ca.Function, upgrade: Callable[[], ca.Function | None] | None = None):
        self.fn = fn
        self._upgrade, self._left = upgrade, UPGRADE_AFTER
        self._job = None  # a background compile (solvers/ccode.py) whose result replaces fn once done
        self._local = threading.local()
        with SYMBOLIC:
            self.sparsity = []
            for i in range(fn.n_out()):
                sp = fn.sparsity_out(i)
                rows, cols = sp.get_triplet()
                arrays = (rows, cols, sp.row(), sp.colind())
                self.sparsity.append(tuple(np.array(a, dtype=int) for a in arrays))

    def _buffers(self) -> tuple:
        fn = self.fn
        with SYMBOLIC:
            buf, evaluate = fn.buffer()
        args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        for i, a in enumerate(args):
            buf.set_arg(i, memoryview(a))
        for i, r in enumerate(res):
            buf.set_res(i, memoryview(r))
        self._local.buffers = b = (buf, evaluate, args, res)
        return b

    def _switch(self) -> None:
        with SYMBOLIC:
            upgrade, self._upgrade = self._upgrade, None
            self._replace(upgrade() if upgrade is not None else None)

    def _replace(self, fn: ca.Function | None) -> None:
        with SYMBOLIC:
            same = fn is not None and all(fn.sparsity_out(i) == self.fn.sparsity_out(i) for i in range(fn.n_out()))
            if same:
                self.fn, self._local = fn, threading.local()  # threads mid-call keep their old buffers

    def adopt(self, job) -> None:
        """Switch to job.result once the job is done (a ccode.Job: the same Function as C code, the same outputs
        bit for bit); looked at on every call (one attribute read)."""
        self._job = job

    def upgrade_now(self) -> None:
        """Switch to the faster Function now, not after UPGRADE_AFTER evaluations."""
        if self._upgrade is not None:
            self._switch()

    def __call__(self, *args) -> list[np.ndarray]:
        if self._upgrade is not None:
            self._left -= 1
            if self._left < 0:
                self._switch()
        job = self._job  # (read once: another thread may take it meanwhile)
        if job is not None and job.done:
            self._job = None
            self._replace(job.result)
        try:
            _, evaluate, dst_args, res = self._local.buffers
        except AttributeError:
            _, evaluate, dst_args, res = self._buffers()
        for dst, src in zip(dst_args, args):
            dst[:] = src
        evaluate()
        return [r.copy() for r in res]
