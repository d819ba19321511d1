"""The Solution of an equilibrium solve: free boundaries, certificates, dense output."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from .formulation.structure import Structure
from .nlp import NLP
from .scene import expr
from .scene.model import Scene
from .transcription import Mesh

if TYPE_CHECKING:
    from .solvers.certificate import Certificate
    from .solvers.transfer import WarmStart

_GX, _GW = np.polynomial.legendre.leggauss(16)
_GX, _GW = (_GX + 1) / 2, _GW / 2
_F64 = np.dtype(float)


@dataclass(frozen=True, eq=False)
class Solution:
    """An equilibrium θ*(s) with its free boundaries and its certificate. Immutable: built once by
    the solver (no field is written afterwards; derived quantities are cached).

    Units are the scene's (the catalogue is dimensionless: ℓ = 1, EI = 1). `free` holds
    free boundaries in units of ℓ; `multipliers` the Lagrange multipliers of the named
    constraints (Lagrangian Π + λ·g); angles in radians.

    A Solution pickles: its declarative parts (structure with its scene, mesh, parameters, the KKT
    point x, λ and the certificate) travel; the NLP (CasADi) does not, and is taken from the
    per-process cache (built there on first use) when needed.
    """

    scene: str  # the scene's name
    params: dict[str, Any]
    x: np.ndarray = field(repr=False)
    lam: np.ndarray = field(repr=False)
    energy: float
    certificate: Certificate
    structure: Structure = field(repr=False)  # what the NLP is built from (choices made, terms kept)
    mesh: Mesh = field(repr=False)
    vary: frozenset[str] = frozenset()  # the parameters the structure was configured to vary
    other_equilibria: tuple[dict[str, Any], ...] = ()  # others the solver saw: energy, verdict, source

    @classmethod
    def build(cls, nlp: NLP, structure: Structure, values: dict[str, Any], x: np.ndarray, lam: np.ndarray,
              energy: float, certificate: Certificate, vary=()) -> Solution:
        """A Solution at the KKT point (x, λ) of `nlp` (its structure `structure`, equal in key)."""
        # (copies: float arrays by ndarray.copy, the rest converted)
        x = x.copy() if type(x) is np.ndarray and x.dtype is _F64 else np.array(x, dtype=float)
        lam = lam.copy() if type(lam) is np.ndarray and lam.dtype is _F64 else np.array(lam, dtype=float)
        x.setflags(write=False)
        lam.setflags(write=False)
        sol = cls.__new__(cls)  # the fields set at once (what the frozen dataclass's __init__ sets, one by one)
        sol.__dict__.update(scene=structure.scene.name, params=dict(values), x=x, lam=lam, energy=float(energy),
                            certificate=certificate, structure=structure, mesh=nlp.mesh, vary=frozenset(vary),
                            other_equilibria=(), _nlp=nlp)
        return sol

    def with_certificate(self, certificate: Certificate) -> Solution:
        """A new Solution at the same point with another certificate (cached values carried over)."""
        new = Solution(self.scene, self.params, self.x, self.lam, self.energy, certificate, self.structure,
                       self.mesh, self.vary, self.other_equilibria)
        carried = ("_nlp", "_geom", "_ends", "_weight", "_companions", "_refined_companion")
        new.__dict__.update({k: v for k, v in self.__dict__.items() if k in carried})
        return new

    def with_others(self, others) -> Solution:
        """The same solution reporting `others` (records of other equilibria seen) in other_equilibria."""
        new = self.with_certificate(self.certificate)
        object.__setattr__(new, "other_equilibria", tuple(others))
        return new

    @cached_property
    def self_intersecting(self) -> bool:
        """Whether the rod crosses itself (r(s) on a fine grid, non-neighbouring chords; the planar model
        lets a rod pass through itself)."""
        from .analysis.crossing import is_self_intersecting

        return is_self_intersecting(self)

    @property
    def nlp(self) -> NLP:
        """The transcribed problem (from the per-process cache; rebuilt there after unpickling)."""
        nlp = self.__dict__.get("_nlp")
        if nlp is None:
            from .solvers.cache import get_nlp

            nlp = self.__dict__["_nlp"] = get_nlp(self.structure, self.mesh)
        return nlp

    def __getstate__(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}  # no NLP, no cached values

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name in ("x", "lam"):
            state[name] = np.array(state[name], dtype=float)
            state[name].setflags(write=False)
        self.__dict__.update(state)

    @property
    def scene_model(self) -> Scene:
        """The declarative scene this is a solution of."""
        return self.structure.scene

    # -- certificate -------------------------------------------------------------------------
    @property
    def kkt_residual(self) -> float:
        return self.certificate.kkt_residual

    @property
    def error_estimate(self) -> float:
        """Estimated error of the free boundaries (units of ℓ) and end angles (nan: not estimated)."""
        return self.certificate.error_estimate

    @property
    def status(self) -> str:
        return self.certificate.status

    @property
    def method(self) -> str:
        return self.certificate.method

    @property
    def iterations(self) -> int:
        return self.certificate.iterations

    @property
    def solve_time(self) -> float:
        """Wall time of the solve that produced this solution [s]."""
        return self.certificate.solve_time_s

    @property
    def extras(self) -> dict[str, Any]:
        """Further certificate values reported by to_dict: the round-off estimate and the move of every
        reported quantity (when estimated), the error estimate and round-off floor of every reported
        quantity (solvers/per_quantity.py), the refinement history (error control)."""
        c = self.certificate
        out: dict[str, Any] = {} if c.roundoff != c.roundoff else {"roundoff_estimate": c.roundoff}
        if c.roundoff_moves is not None:
            out["roundoff_moves"] = dict(c.roundoff_moves)
        per = self.quantity_estimates()
        if per is not None:  # every reported quantity's estimate and round-off floor
            out["estimates"], out["estimate_floors"] = dict(per[0]), dict(per[1])
        if c.refinement is not None:
            out["refinement"] = c.refinement
        return out

    def quantity_estimates(self) -> tuple[dict[str, float], dict[str, float]] | None:
        """(error estimate, round-off floor) of every reported quantity, by name in its own units
        (solvers/per_quantity.py; docs/stability.md), or None where the solve was not estimated. Computed on
        the first call (from the companion solutions of the error estimate, solved again after unpickling),
        so that a solve pays for them only where they are asked for (the JSON output, `check --bounds`)."""
        c = self.certificate
        if c.estimates is not None:
            return dict(c.estimates), dict(c.estimate_floors or {})
        if c.discretization != c.discretization:  # not estimated (estimate_error=False)
            return None
        per = self.__dict__.get("_per_quantity")
        if per is None:
            from .solvers.certificate import estimates
            from .solvers.per_quantity import quantity_estimates

            if "_companions" not in self.__dict__:  # unpickled: the certificate's companion solves, again
                estimates(self.structure.scene, dict(self.params), self.nlp, self)
            per = quantity_estimates(self.nlp, self, c.discretization, dict(c.roundoff_moves or {}))
            self.__dict__["_per_quantity"] = per
        return dict(per[0]), dict(per[1])

    def warm_start(self) -> WarmStart:
        """The KKT point as a small picklable warm start for `solve(..., start=...)`."""
        from .solvers.transfer import WarmStart

        return WarmStart(self.x, self.lam, self.structure, self.mesh)

    # -- geometry ----------------------------------------------------------------------------
    @cached_property
    def _geom(self):
        starts, lengths, ell = self.nlp.eval_geometry(self.x, self.nlp.pvec(self.params))
        return starts, lengths, float(ell[0])

    @property
    def length(self) -> float:
        return self._geom[2]

    @property
    def phases(self) -> list[dict[str, Any]]:
        starts, lengths, _ = self._geom
        return [
            {"name": ph.name, "kind": ph.kind, "start": float(s0), "length": float(L)}
            for ph, s0, L in zip(self.nlp.structure.phases, starts, lengths)
        ]

    @property
    def free(self) -> dict[str, float]:
        """Free boundaries (free phase lengths) in units of ℓ, and the boundary positions the scene
        names (e.g. the sleeve exit a2 of the arm scale)."""
        ell = self.length
        out = {n: float(self.x[i]) / ell for n, i in self.nlp.free_index.items()}
        names = [ph.name for ph in self.nlp.structure.phases]
        starts, lengths, _ = self._geom
        for name, where in self.structure.scene.boundaries:
            phase, side = where.split(".")
            i = names.index(phase)
            out[name] = float(starts[i] + (lengths[i] if side == "end" else 0.0)) / ell
        return out

    @property
    def multipliers(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.nlp.g_names, self.lam)}

    @cached_property
    def _ends(self) -> np.ndarray:
        return self.nlp.eval_ends(self.x, self.nlp.pvec(self.params))[0]

    @property
    def theta0(self) -> float:
        """θ(0) [rad]."""
        return float(self._ends[0])

    @property
    def thetal(self) -> float:
        """θ(ℓ) [rad]."""
        return float(self._ends[1])

    @property
    def end_moment(self) -> float | None:
        """Reaction moment of a clamp at ξ = 0 (the moment the clamp applies, potential −M θ)."""
        lam = self.multipliers.get("clamp:start")
        return None if lam is None else -lam

    # -- dense output --------------------------------------------------------------------------
    def _eval(self, s, derivative: int, side: str = "+") -> np.ndarray:
        if side not in ("+", "-"):
            raise ValueError("side must be '+' (right limit) or '-' (left limit)")
        s = np.atleast_1d(np.asarray(s, dtype=float))
        out = np.empty_like(s)
        starts, lengths, ell = self._geom
        pv = self.nlp.pvec(self.params)
        for i, ph in enumerate(self.nlp.structure.phases):
            s0, L = starts[i], lengths[i]
            last = i == len(starts) - 1
            if side == "+":
                mask = (s >= s0) & ((s <= s0 + L) if last else (s < s0 + L))
            else:
                mask = ((s >= s0) if i == 0 else (s > s0)) & (s <= s0 + L)
            if i == 0:
                mask |= s < s0
            if last:
                mask |= s > s0 + L
            if not mask.any():
                continue
            if ph.kind == "free":
                vals = self.x[self.nlp.theta_slices[ph.name]]
                tau = np.clip((s[mask] - s0) / L, 0.0, 1.0)
                out[mask] = self.nlp.transcription.interpolate(vals, tau, derivative) / L**derivative
            else:
                env = dict(zip(self.nlp.structure.numeric, pv))
                env.update({k: v for k, v in self.params.items() if isinstance(v, str) or v is None})
                out[mask] = float(expr.evaluate(ph.angle, env)) if derivative == 0 else 0.0
        return out

    def theta(self, s) -> np.ndarray:
        """θ(s) [rad] from the collocation polynomials."""
        return self._eval(s, 0)

    def dtheta(self, s, side: str = "+") -> np.ndarray:
        """θ'(s) (curvature) from the collocation polynomials; at a phase boundary the
        right limit (side '+') or the left limit (side '-'), e.g. θ'(γ⁻) at the peel front."""
        return self._eval(s, 1, side)

    def ddtheta(self, s, side: str = "+") -> np.ndarray:
        return self._eval(s, 2, side)

    def position(self, s) -> np.ndarray:
        """r(s) = (X, Y) relative to the anchor point, by Gauss quadrature of t(θ): shape (2,) for a
        scalar s, (n, 2) for an array of n arc lengths."""
        if np.ndim(s) == 0:
            return self.position([float(s)])[0]
        s = np.atleast_1d(np.asarray(s, dtype=float))
        starts, lengths, ell = self._geom
        a = self.nlp.structure.anchor
        s_a = starts[a] if a < len(starts) else ell
        out = np.empty((s.size, 2))
        for k, sk in enumerate(s):
            out[k] = self._integrate_tangent(s_a, sk, starts, lengths)
        return out

    def _integrate_tangent(self, a: float, b: float, starts, lengths) -> np.ndarray:
        sign = 1.0 if b >= a else -1.0
        lo, hi = min(a, b), max(a, b)
        total = np.zeros(2)
        # integrate piecewise over the collocation intervals (smooth pieces)
        cuts = [lo, hi]
        for s0, L in zip(starts, lengths):
            for tb in self.nlp.mesh.breaks:
                c = s0 + L * tb
                if lo < c < hi:
                    cuts.append(c)
        cuts = np.unique(cuts)
        for c0, c1 in zip(cuts[:-1], cuts[1:]):
            ss = c0 + (c1 - c0) * _GX
            th = self.theta(ss)
            total += (c1 - c0) * np.array([np.sum(_GW * np.cos(th)), np.sum(_GW * np.sin(th))])
        return sign * total

    def _phase_at(self, s: float, side: str = "+") -> int:
        """Index of the phase that holds arc length s (at a boundary: right or left limit)."""
        starts, lengths, _ = self._geom
        n = len(starts)
        for i in range(n):
            lo, hi = starts[i], starts[i] + lengths[i]
            if side == "+" and (s < hi or i == n - 1) and (s >= lo or i == 0):
                return i
            if side == "-" and (s <= hi or i == n - 1) and (s > lo or i == 0):
                return i
        return n - 1

    def _fields(self, s: float, side: str = "+"):
        before, after, EI, k0, s_a = self.nlp.fields(s, self.x, self.nlp.pvec(self.params))
        if self.nlp.positions:
            lever = -self._n(s, side)
        else:
            s_a = float(s_a)
            lever = np.array(before if (s < s_a or (side == "-" and s <= s_a)) else after).ravel()
        return lever, float(EI), float(k0)

    @cached_property
    def _weight(self) -> tuple[float, np.ndarray]:
        q, g_hat = self.nlp.weight(self.x, self.nlp.pvec(self.params))
        return float(q), np.array(g_hat).ravel()

    def _n(self, s: float, side: str = "+") -> np.ndarray:
        """Positions mode: n(s) from the chord multiplier of the phase (n at its inner end, the one
        toward the anchor) and n' = −q ĝ; on a phase held by two pins, its axial part only."""
        i = self._phase_at(s, side)
        starts, lengths, _ = self._geom
        inner = starts[i] if i >= self.nlp.structure.anchor else starts[i] + lengths[i]
        q, g_hat = self._weight
        mult = self.multipliers
        names = self.nlp.chord_names[i]
        if len(names) == 1:  # axial chord: n = N t
            t = np.array([np.cos(self.theta(s)[0]), np.sin(self.theta(s)[0])])
            return (mult[names[0]] - q * (s - inner) * (g_hat @ t)) * t
        return np.array([mult[names[0]], mult[names[1]]]) - q * (s - inner) * g_hat

    def contact_force(self, s, side: str = "+") -> np.ndarray:
        """n(s), the contact force (the force the part beyond s exerts on the part before it).

        In positions mode (a scene with pins) it comes from the multipliers of the chord
        constraints; otherwise it is −Φ(s), statically determined by the dead loads from the anchor."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return np.array([-self._fields(sk, side)[0] for sk in s])

    def moment(self, s) -> np.ndarray:
        """m(s) = EI (θ' − κ0), the bending moment (4.33)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        dth = self.dtheta(s)
        return np.array([f[1] * (dk - f[2]) for dk, f in zip(dth, map(self._fields, s))])

    def material_force(self, s, side: str = "+") -> np.ndarray:
        """C(s) = ρ0ψ − n·r' − m θ' (4.90), static: EI(θ'−κ0)²/2 − n·t − EI(θ'−κ0)θ'.

        At a phase boundary, the right (side '+') or left ('-') limit."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        th, dth = self.theta(s), self.dtheta(s, side)
        out = np.empty_like(s)
        for k, sk in enumerate(s):
            lever, EI, k0 = self._fields(sk, side)
            m = EI * (dth[k] - k0)
            out[k] = 0.5 * EI * (dth[k] - k0) ** 2 + lever @ [np.cos(th[k]), np.sin(th[k])] - m * dth[k]
        return out

    def conserved(self, s, side: str = "+") -> np.ndarray:
        """C(s) − ρ0 g ĝ·r(s): constant along a rod under dead loads and its weight (4.103), across
        the phase boundaries too where no material force is supplied (the sleeve edges, (4.111)₃)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        q, g_hat = self._weight
        return self.material_force(s, side) - q * (self.position(s) @ g_hat)

    def reactions(self) -> dict[str, dict[str, Any]]:
        """The reactions of the pins (positions mode), from their multipliers: for each pin, the
        `force` F its support applies to the rod at that point (−ν), its `axial` part F·t (the
        Eshelby-like force where a curvature jumps) and `normal` part, and the singular `moment`
        M = m(s⁻) − m(s⁺) there (from the θ-link multiplier; None at a rod end). A phase held by two
        pins also carries a distributed normal force (per length) that balances the normal part of
        its weight (4.108); the pin at its outer end carries its resultant, which is taken out of F
        and reported as `distributed[phase]`. {} for a scene without pins."""
        from .reactions import pin_reactions

        nlp = self.nlp
        if not nlp.positions:
            return {}
        starts, lengths, ell = self._geom
        pv = nlp.pvec(self.params)

        def theta(i: int, tau: float) -> float:
            s = starts[i] + tau * lengths[i]
            return float(self._eval(s, 0, "-" if tau == 1.0 else "+")[0])

        def rigidity(s: float) -> tuple[float, float]:
            _, _, EI, k0, _ = nlp.fields(s, self.x, pv)
            return float(EI), float(k0)

        raw = pin_reactions(nlp, self.multipliers, starts, lengths, self.length, self._weight, theta, rigidity)
        out: dict[str, dict[str, Any]] = {}
        for name, r in raw.items():
            if name == "distributed":
                out[name] = {ph: np.array(f, dtype=float) for ph, f in r.items()}
                continue
            out[name] = dict(r, force=np.array(r["force"], dtype=float), axial=float(r["axial"]),
                             normal=float(r["normal"]), moment=None if r["moment"] is None else float(r["moment"]))
        return out

    def outputs(self) -> dict[str, float]:
        """The scene's declared outputs, evaluated on the solution. Names available to them: the
        parameters, the free boundaries, theta0, thetal, dtheta0, dthetal (θ' at the ends), X0, Y0,
        Xl, Yl (end positions relative to the anchor), energy."""
        decl = self.structure.scene.outputs
        if not decl:
            return {}
        r = self.position([0.0, self.length])
        env = {k: v for k, v in self.params.items()}
        env.update(self.free)
        env.update(theta0=self.theta0, thetal=self.thetal, dtheta0=float(self.dtheta(0.0)[0]),
                   dthetal=float(self.dtheta(self.length, "-")[0]), X0=r[0, 0], Y0=r[0, 1], Xl=r[1, 0],
                   Yl=r[1, 1], energy=self.energy)
        return {name: float(expr.evaluate(text, env)) for name, text in decl}

    # -- stability -------------------------------------------------------------------------------
    def stability(self):
        """The stability verdict (reduced Hessian): see ocp_elastica.stability.analyse."""
        if "_stability" not in self.__dict__:
            from .analysis.stability import analyse

            self.__dict__["_stability"] = analyse(self)
        return self.__dict__["_stability"]

    def criteria(self) -> dict[str, Any]:
        """Jacobi/Riccati cross-checks and the seed's criteria, where they apply (else {})."""
        from .analysis.stability import criteria

        return criteria(self)

    # -- report --------------------------------------------------------------------------------
    def to_dict(self, stability: bool = False) -> dict[str, Any]:
        d: dict[str, Any] = {
            "scene": self.scene,
            "params": {k: v for k, v in self.params.items() if v is not None},
            "free": self.free,
            "theta0": self.theta0,
            "thetal": self.thetal,
            "energy": self.energy,
            "multipliers": self.multipliers,
            "kkt_residual": self.kkt_residual,
            "error_estimate": self.error_estimate,
            "solve_time_s": self.solve_time,
            "mesh": {"intervals": self.mesh.intervals, "degree": self.mesh.degree, "breaks": self.mesh.kind},
            "transcription": self.mesh.family,
            "status": self.status,
            "method": self.method,
            "iterations": self.iterations,
            "self_intersecting": self.self_intersecting,
            "other_equilibria": [dict(o) for o in self.other_equilibria],
        }
        if self.end_moment is not None:
            d["end_moment"] = self.end_moment
        links = {k[5:]: -v for k, v in self.multipliers.items() if k.startswith("link:")}
        if links:
            d["boundary_moments"] = links  # EI θ' at each phase link, from its multiplier
        reactions = self.reactions()
        if reactions:
            b = np.array(self.structure.scene.reaction_basis)
            rep: dict[str, Any] = {}
            for name, r in reactions.items():
                if name == "distributed":
                    rep.update({f"distributed_{ph}": (b @ f).tolist() for ph, f in r.items()})
                    continue
                rep[f"F_{name}"] = (b @ r["force"]).tolist()
                if r["moment"] is not None:
                    rep[f"M_{name}"] = r["moment"]
                rep[f"eshelby_{name}"] = r["axial"]
            d["reactions"] = rep
        d.update(self.outputs())
        ends = self.boundary_positions()
        d["r0"], d["rl"], d["boundary_positions"] = ends["start"], ends["end"], ends  # [X, Y] from the anchor
        if stability:
            d["stability"] = self.stability().to_dict()
            d["criteria"] = self.criteria()
        d.update(self.extras)
        return d

    # -- the data a user came for (additive: positions of the ends and boundaries, a profile table) ----
    def boundary_positions(self) -> dict[str, list[float]]:
        """r at ξ = 0, at every phase boundary ('PHASE.end' of all but the last phase) and at ξ = ℓ, as
        [X, Y] relative to the anchor (units of the scene)."""
        starts, lengths, ell = self._geom
        names = ["start"] + [f"{ph.name}.end" for ph in self.nlp.structure.phases[:-1]] + ["end"]
        where = [0.0] + [float(s0 + L) for s0, L in zip(starts[:-1], lengths[:-1])] + [ell]
        r = self.position(where)
        return {n: [float(x), float(y)] for n, (x, y) in zip(names, r)}

    PROFILE_COLUMNS = ("s", "theta", "dtheta", "X", "Y", "n1", "n2", "m", "C")

    def profile(self, samples: int = 401) -> np.ndarray:
        """A table on a fine grid of s ∈ [0, ℓ] (about `samples` points, every phase boundary included, the
        last row at s = ℓ), columns PROFILE_COLUMNS: s, θ [rad], θ', X, Y (r(s) relative to the anchor),
        n1, n2 (the contact force n(s)), m(s) = EI (θ' − κ0) and the material force C(s); at a phase
        boundary the right limit (the left one at s = ℓ)."""
        starts, lengths, ell = self._geom
        s = np.unique(np.concatenate([np.linspace(0.0, ell, max(int(samples), 2)), np.asarray(starts, float)]))
        s = s[(s >= 0.0) & (s <= ell)]
        r = np.empty((s.size, 2))
        r[0] = self.position(float(s[0]))
        for k in range(1, s.size):  # cumulative: one short quadrature per grid step
            r[k] = r[k - 1] + self._integrate_tangent(s[k - 1], s[k], starts, lengths)
        side = ["+"] * (s.size - 1) + ["-"]
        n = np.array([self.contact_force(sk, sd)[0] for sk, sd in zip(s, side)])
        c = np.array([self.material_force(sk, sd)[0] for sk, sd in zip(s, side)])
        dth = np.array([self.dtheta(sk, sd)[0] for sk, sd in zip(s, side)])
        th = np.concatenate([self.theta(s[:-1]), self._eval(s[-1:], 0, "-")])
        return np.column_stack([s, th, dth, r[:, 0], r[:, 1], n[:, 0], n[:, 1], self.moment(s), c])

    def record(self, stability: bool = True) -> dict[str, Any]:
        """A plain record of the solution (floats, lists, strings, None; nested dicts): parameters, free
        boundaries, end angles and positions (relative to the anchor), energy, multipliers by name,
        reactions, outputs, the certificate, the mesh and (`stability`) the stability summary. It pickles
        and goes into json.dumps unchanged: what a worker returns."""
        r = self.position([0.0, self.length])
        rec: dict[str, Any] = {
            "scene": self.scene,
            "params": {k: v for k, v in self.params.items() if v is not None},
            "free": self.free,
            "theta0": self.theta0,
            "thetal": self.thetal,
            "r0": r[0].tolist(),
            "rl": r[1].tolist(),
            "energy": self.energy,
            "multipliers": self.multipliers,
            "reactions": self.reactions(),
            "outputs": self.outputs(),
            "certificate": self.certificate.to_dict(),
            "mesh": {"intervals": self.mesh.intervals, "degree": self.mesh.degree, "breaks": list(self.mesh.breaks)},
            "self_intersecting": self.self_intersecting,
            "other_equilibria": [dict(o) for o in self.other_equilibria],
        }
        if stability:
            st = self.stability()
            rec["stability"] = {"verdict": st.verdict, "stable": st.stable,
                                "negative_eigenvalues": st.negative_eigenvalues, "lambda_min": st.lambda_min,
                                "eigenvalues": st.eigenvalues, "interface_stiffness": st.interface_stiffness}
        return _plain(rec)


def _plain(v: Any) -> Any:
    """numpy values and containers as plain floats, ints, lists and dicts (JSON-ready)."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    return v
