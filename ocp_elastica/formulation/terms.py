"""Energy terms and constraints as builders, registered by kind.

A builder turns one term of a scene into contributions to the NLP: energy added to Π, and named
constraint rows g = 0 (whose multipliers are the contact forces and moments). It sees the rod
only through an `Assembly`: the unknowns (`Layout`), the phase geometry, the environment of
expressions, and `integrate(i, density)` — the quadrature of a density e(s, θ, θ') over phase i,
whatever the transcription (free phases) or the fixed angle (fixed phases, Gauss–Legendre).

`KINDS` (kind -> builder) are the kinds a scene may declare (`[[terms]]`); `INTRINSIC` are built
for every scene (bending, the rod's weight, θ-continuity between phases). A new term kind is one
new builder class with `kind`, `validate` and `build`, registered with `@register`.

Dead loads (end forces, the weight) are recorded by their builders and enter Π through one of
two strategies (`LeverLoads`, `PositionLoads`), chosen by whether some term needs the boundary
positions as unknowns (a pin does).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from ..scene import expr
from ..transcription.base import _leggauss

_GL_X, _GL_W = _leggauss(8)  # (numpy's leggauss(8), kept: the transcriptions' gauss(8) and radau(6) read it too)
_GL_X, _GL_W = (_GL_X + 1) / 2, _GL_W / 2  # fixed phases: smooth fields against a constant angle

# constraint row order (the order of g): clamps, spans, chords, pins, links
CLAMP, SPAN, CHORD, PIN, LINK = range(5)

Density = Callable[[Any, Any, Any], Any]  # (s, θ, θ') at quadrature points -> density there (or a tuple
# of terms, summed in order)


@dataclass
class Loads:
    """The dead loads the builders record: end forces (by end, each [P1, P2]) and the weight q ĝ."""

    forces: dict[str, list] = field(default_factory=lambda: {"start": [], "end": []})
    q: Any = None
    g_hat: list = field(default_factory=lambda: [0.0, 0.0])
    q_along: Callable | None = None  # a weight varying along s: (s, ℓ) ↦ ∫₀ˢ q dσ (then q is None)

    def lever(self, s, before: bool, ell) -> list:
        """Φ(s) = −n(s) with the anchor fixed: P0 + q s ĝ before the anchor, −Pℓ − q (ℓ − s) ĝ after."""
        phi = [0.0, 0.0]
        for P in self.forces["start" if before else "end"]:
            phi = [phi[0] + (P[0] if before else -P[0]), phi[1] + (P[1] if before else -P[1])]
        if self.q is not None or self.q_along is not None:
            w = self.carried(s, before, ell)
            phi = [phi[0] + w * self.g_hat[0], phi[1] + w * self.g_hat[1]]
        return phi

    def lever_vanishes(self, before: bool) -> bool:
        """Whether Φ is identically [0.0, 0.0] on that side of the anchor: no end force there and no weight."""
        return not self.forces["start" if before else "end"] and self.q is None and self.q_along is None

    def carried(self, s, before: bool, ell):
        """± the weight between s and the free end: ∫₀ˢ q before the anchor, −∫ₛ^ℓ q after it."""
        if self.q_along is None:
            return self.q * (s if before else -(ell - s))
        below = self.q_along(s, ell)
        return below if before else below - self.q_along(ell, ell)

    @property
    def any(self) -> bool:
        return bool(self.forces["start"] or self.forces["end"] or self.q is not None or self.q_along is not None)


@dataclass
class Assembly:
    """What builders write into: energy pieces and constraint rows, over a layout and a transcription."""

    structure: Any
    env: dict[str, Any]
    layout: Any  # formulation.layout.Layout
    geometry: Any  # formulation.layout.Geometry
    transcription: Any  # transcription.base.Transcription
    loads: Loads = field(default_factory=Loads)
    energy: list = field(default_factory=list)
    densities: dict[int, list] = field(default_factory=dict)  # phase index -> energy densities
    rows: list = field(default_factory=list)  # (stage, key, seq, expression, name)
    chord_names: dict[int, list[str]] = field(default_factory=dict)
    pin_names: dict[int, tuple[str, str]] = field(default_factory=dict)
    deferred: bool = False  # free-phase integrals as placeholders (formulation/intervals.py sums them)
    integrals: list = field(default_factory=list)  # (phase index, densities, placeholder SX symbol)

    # the whole-phase quadrature (points, weights, value and derivative operators), built on first use
    @cached_property
    def _tau(self):
        return ca.DM(self.transcription.quadrature_tau())

    @cached_property
    def _w(self):
        return ca.DM(self.transcription.quadrature_weights())

    @cached_property
    def _V(self):
        return _selection(self.transcription.value_operator())

    @cached_property
    def _D(self):
        return _dm(self.transcription.derivative_operator())

    # -- reading the rod ----------------------------------------------------------------------
    @property
    def phases(self):
        return self.structure.phases

    def evaluate(self, e, **extra):
        return expr.evaluate(e, dict(self.env, **extra) if extra else self.env)

    @cached_property
    def turns(self) -> int:
        """θ_ref of the free phases in quarter turns (reference_turns)."""
        return reference_turns(self.structure, self.env)

    def deviation(self, th):
        """φ = θ − θ_ref of nodal or point values θ of a free phase (exact near θ_ref: Sterbenz)."""
        return th - self.turns * _QUARTER if self.turns else th

    def tangent(self, i: int, th) -> tuple[Any, Any]:
        """(cos θ, sin θ) of angles θ on phase i: on a free phase through φ = θ − θ_ref (tangent_of)."""
        if self.phases[i].kind != "free":
            return ca.cos(th), ca.sin(th)
        return tangent_of(self.deviation(th), self.turns)

    def angle(self, i: int):
        """θ of phase i at its quadrature points: the transcription's values, or the fixed angle."""
        ph = self.phases[i]
        if ph.kind == "free":
            th = self.layout.theta[ph.name]
            return th[self._V] if isinstance(self._V, list) else ca.mtimes(self._V, th)
        return self.evaluate(ph.angle)

    def end_theta(self, at: str):
        """θ at the rod's start or end when that phase is free (an unknown), else None."""
        ph = self.phases[0 if at == "start" else -1]
        if ph.kind != "free":
            return None
        first, last = self.transcription.end_values(self.layout.theta[ph.name])
        return first if at == "start" else last

    def boundary_theta(self, i: int, side: str):
        """θ at the start (side 'start') or end of phase i: a node or the fixed angle."""
        ph = self.phases[i]
        if ph.kind != "free":
            return self.evaluate(ph.angle)
        first, last = self.transcription.end_values(self.layout.theta[ph.name])
        return first if side == "start" else last

    def integrate(self, i: int, density: Density):
        """∫ density(s, θ, θ') ds over phase i (units of the density × length), as one expression."""
        ph, L, s0 = self.phases[i], self.geometry.lengths[i], self.geometry.starts[i]
        if ph.kind == "free":
            if self.deferred:
                return self._defer(i, (density,))
            th = self.layout.theta[ph.name]
            return self.quadrature(i, (density,), self._tau, self._w, self.angle(i), self._D, th)
        dens = ca.SX(_total(density(s0 + L * ca.DM(_GL_X), self.angle(i), 0.0)))
        return L * dens if dens.numel() == 1 else L * ca.dot(ca.DM(_GL_W), dens)  # a constant: exact

    def quadrature(self, i: int, fns, tau, w, th_q, D, th):
        """L Σ_q w_q Σ_f f(s_q, θ_q, θ'_q) on free phase i: the points τ_q (s = s0 + L τ), weights w_q,
        angles θ_q there, and θ' = (D θ) / L of the nodal values θ — of the whole phase or of one interval."""
        L, s0 = self.geometry.lengths[i], self.geometry.starts[i]
        args = (s0 + L * tau, th_q, ca.mtimes(D, self.deviation(th)) / L)  # D θ = D φ: rows of D sum to 0
        return L * ca.dot(w, _total(*(f(*args) for f in fns)))

    def _defer(self, i: int, fns) -> Any:
        """A placeholder for the integral of the densities fns over free phase i (summed per interval)."""
        sym = ca.SX.sym(f"I{len(self.integrals)}")
        self.integrals.append((i, tuple(fns), sym))
        return sym

    def _phase_energy(self, J, i: int):
        """J plus the integral over phase i of all the densities added to it (one quadrature)."""
        fns = self.densities.get(i, [])
        if not fns:
            return J
        ph, L, s0 = self.phases[i], self.geometry.lengths[i], self.geometry.starts[i]
        if ph.kind == "free":
            if self.deferred:
                return J + self._defer(i, fns)
            return J + self.quadrature(i, fns, self._tau, self._w, self.angle(i), self._D, self.layout.theta[ph.name])
        # fixed phase: smooth fields against the fixed angle, the densities evaluated at the 8 points at once
        dens = _total(0.0, *(f(s0 + L * ca.DM(_GL_X), self.angle(i), 0.0) for f in fns))
        dens = dens if isinstance(dens, (ca.SX, ca.MX)) else ca.SX(dens)
        if isinstance(J, ca.SX) and isinstance(dens, ca.SX) and dens.is_zero():
            return J  # (J + L w 0 simplifies to J itself: the sum below would return this very node, ~0.4 ms later)
        for q, wg in enumerate(_GL_W):  # (summed point by point, as the loop over the points did)
            J = J + L * wg * (dens[q] if dens.numel() > 1 else dens)
        return J

    # -- writing the NLP ----------------------------------------------------------------------
    def add_energy(self, e) -> None:
        """A term of Π (an expression of the unknowns and parameters)."""
        self.energy.append(e)

    def add_density(self, i: int, density: Density) -> None:
        """An energy density e(s, θ, θ') on phase i (a term or a tuple of terms): Π += ∫ e ds, integrated
        together with the phase's other densities."""
        self.densities.setdefault(i, []).append(density)

    def constrain(self, e, name: str, stage: int, key: int = 0) -> None:
        self.rows.append((stage, key, len(self.rows), e, name))

    def result(self) -> tuple[Any, Any, list[str]]:
        """(Π, g, names of the rows of g)."""
        J = 0.0
        for i in range(len(self.phases)):
            J = self._phase_energy(J, i)
        for e in self.energy:
            J = J + e
        rows = sorted(self.rows, key=lambda r: r[:3])
        g = ca.vertcat(*[r[3] for r in rows]) if rows else ca.SX(0, 1)
        return J, g, [r[4] for r in rows]


_QUARTER = np.pi / 2  # fl(π/2): θ_ref = k·fl(π/2), its sine and cosine taken as those of k·π/2 exactly


def reference_turns(structure: Any, env: dict[str, Any]) -> int:
    """The reference angle θ_ref = k·π/2 of every free phase, as k: the quarter turn nearest the first clamp
    whose angle is a constant (0 without one). The θ nodes stay the unknowns; derivatives (D θ = D φ) and
    the tangent are computed from the deviation φ = θ − θ_ref, exact where θ is near θ_ref, so that a state
    at θ_ref (a vertical straight column, θ ≡ −π/2) has a residual at the round-off of φ, not of |θ|."""
    for t in structure.terms:
        if t.kind != "clamp":
            continue
        v = expr.evaluate(t.value, env)
        if isinstance(v, ca.SX):
            if not v.is_constant():
                continue
            v = float(v)
        return int(round(float(v) / _QUARTER))
    return 0


def tangent_of(phi: Any, turns: int) -> tuple[Any, Any]:
    """(cos θ, sin θ) for θ = k·π/2 + φ, k = turns: the quarter turn's cosine and sine exact (0, ±1)."""
    c, s = ca.cos(phi), ca.sin(phi)
    return ((c, s), (-s, c), (-c, -s), (s, -c))[turns % 4]


def _total(*terms):
    """terms[0] + terms[1] + … in that order; a tuple among them contributes its terms in order."""
    flat = [u for t in terms for u in (t if isinstance(t, tuple) else (t,))]
    out = flat[0]
    for t in flat[1:]:
        out = out + t
    return out


def _selection(op) -> Any:
    """A value operator that only picks nodes, as an index list (cheaper SX); else a DM."""
    op = op.tocsr()
    if np.all(np.diff(op.indptr) == 1) and np.all(op.data == 1.0):
        return [int(c) for c in op.indices]
    return _dm(op)


def _dm(op) -> Any:
    """A scipy sparse matrix as a sparse DM, directly from its CSC arrays."""
    op = op.tocsc()
    op.sort_indices()
    return ca.DM(ca.Sparsity(op.shape[0], op.shape[1], op.indptr.tolist(), op.indices.tolist()), op.data)


# -- the registry -----------------------------------------------------------------------------
class TermBuilder:
    """One kind of term. `validate` checks a declared term without parameter values (SceneError);
    `build` adds its energy and constraints to an Assembly (term is None for intrinsic ones)."""

    kind: str = ""
    declared: bool = True  # a kind a scene declares in [[terms]] (False: built for every scene)
    needs_positions: bool = False  # the boundary positions are unknowns when such a term is present

    def validate(self, scene: Any, term: Any) -> None:
        return None

    def build(self, asm: Assembly, term: Any) -> None:
        raise NotImplementedError


KINDS: dict[str, TermBuilder] = {}
INTRINSIC: list[TermBuilder] = []


def register(cls: type[TermBuilder]) -> type[TermBuilder]:
    builder = cls()
    if builder.declared:
        KINDS[builder.kind] = builder
    else:
        INTRINSIC.append(builder)
    return cls


def needs_positions(terms) -> bool:
    return any(KINDS[t.kind].needs_positions for t in terms)


from . import builders as _builders  # noqa: E402,F401  (registers the kinds)
