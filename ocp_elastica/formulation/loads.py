"""How dead loads (end forces, the weight) enter Π: two strategies.

LeverLoads (no positions among the unknowns): the anchor r(s_a) is fixed in space, so
Π_load = ∫ Φ(s)·t(θ(s)) ds with the lever Φ = P0 + q s ĝ before the anchor and
−Pℓ − q (ℓ − s) ĝ after it (Φ is minus the contact force n, see (4.148)).

PositionLoads (the boundary positions R_k are unknowns, e.g. a scene with pins): the forces act
on the end positions, −P·R; the weight of phase i relative to its outer end R_out (away from the
anchor) is −q ∫ ĝ·r ds = −q L ĝ·R_out + ∫ φ_i(s)·t ds with φ_i = −q (s_end − s) ĝ before the
anchor and q (s − s_start) ĝ after it; a chord constraint per phase ties R_{i+1} − R_i to ∫ t ds,
and its multiplier is the contact force n at the phase's inner end.
"""

from __future__ import annotations

import casadi as ca

from ..errors import SceneError
from .terms import CHORD, Assembly


def _along(phi, t) -> tuple:
    """φ·t (t = (cos θ, sin θ), Assembly.tangent), as its two terms."""
    return phi[0] * t[0], phi[1] * t[1]


class LeverLoads:
    """Dead loads through their lever from the anchor."""

    def build(self, asm: Assembly) -> None:
        loads, geo = asm.loads, asm.geometry
        if not loads.any:
            return
        for i in range(len(asm.phases)):
            before = i < geo.anchor
            if loads.lever_vanishes(before):
                continue  # (Φ·t = 0 t₁ + 0 t₂: the density would add exact zeros, which Π's expression drops)
            asm.add_density(i, lambda s, th, dth, b=before, i=i: _along(loads.lever(s, b, geo.ell), asm.tangent(i, th)))


class PositionLoads:
    """Dead loads on the boundary positions; chords link the positions to the angles."""

    def build(self, asm: Assembly) -> None:
        loads, R = asm.loads, asm.layout.R
        if loads.q_along is not None:
            raise SceneError(f"scene {asm.structure.scene.name}: a weight varying along s (rod.weight of s or of a "
                             f"function of s) needs a scene without pins (the lever strategy); with pins: not yet")
        for P in loads.forces["start"]:
            asm.add_energy(-(P[0] * R[0][0] + P[1] * R[0][1]))
        for P in loads.forces["end"]:
            asm.add_energy(-(P[0] * R[-1][0] + P[1] * R[-1][1]))
        for i in range(len(asm.phases)):
            if loads.q is not None:
                self._weight(asm, i)
            self._chord(asm, i)

    @staticmethod
    def _weight(asm: Assembly, i: int) -> None:
        loads, geo, R = asm.loads, asm.geometry, asm.layout.R
        q, g, L, s0 = loads.q, loads.g_hat, geo.lengths[i], geo.starts[i]
        before = i < geo.anchor
        out = R[i] if before else R[i + 1]
        asm.add_energy(-q * L * (g[0] * out[0] + g[1] * out[1]))

        def density(s, th, dth):
            arm = -(s0 + L - s) if before else s - s0
            return _along([q * arm * g[0], q * arm * g[1]], asm.tangent(i, th))

        asm.add_density(i, density)

    @staticmethod
    def _chord(asm: Assembly, i: int) -> None:
        ph, L, R = asm.phases[i], asm.geometry.lengths[i], asm.layout.R
        chord = R[i + 1] - R[i]
        if ph.kind == "free":
            run = ca.vertcat(asm.integrate(i, lambda s, th, dth: asm.tangent(i, th)[0]),
                             asm.integrate(i, lambda s, th, dth: asm.tangent(i, th)[1]))
            comps = [((chord - run)[0], "x"), ((chord - run)[1], "y")]
        else:
            ang = asm.evaluate(ph.angle)
            tang = ca.vertcat(ca.cos(ang), ca.sin(ang))
            if i in asm.layout.pinned_length:  # held by its pins: only the axial chord (its length)
                comps = [(ca.dot(chord, tang) - L, "t")]
            else:
                comps = [((chord - L * tang)[0], "x"), ((chord - L * tang)[1], "y")]
        asm.chord_names[i] = []
        for c, lab in comps:
            name = f"chord:{ph.name}.{lab}"
            asm.constrain(c, name, CHORD)
            asm.chord_names[i].append(name)


def assemble(structure, transcription, layout, geometry, env, deferred: bool = False) -> Assembly:
    """Build every term of the structure on the transcription: Π and the named constraints (deferred:
    the free-phase integrals as placeholders, for formulation/intervals.py)."""
    from .terms import INTRINSIC, KINDS

    asm = Assembly(structure, env, layout, geometry, transcription, deferred=deferred)
    for builder in INTRINSIC:
        builder.build(asm, None)
    for t in structure.terms:
        KINDS[t.kind].build(asm, t)
    (PositionLoads() if layout.positions else LeverLoads()).build(asm)
    return asm
