"""The first solve's cheaper build steps give what the steps they replace gave.

- expr._compiled turns integer literals into floats in place (no NodeTransformer pass): the same code object as
  the transformer's tree, the same messages for the literals it refuses.
- Assembly._phase_energy skips a fixed phase whose densities vanish: the same Π expression (the node the
  point-by-point sum J + L w·0 returns), evaluated against the point-by-point sum on random inputs.
"""

import ast
import copy
import math

import casadi as ca
import numpy as np
import pytest

from ocp_elastica.errors import ExpressionError
from ocp_elastica.formulation import terms
from ocp_elastica.formulation.structure import configure
from ocp_elastica.nlp import NLP
from ocp_elastica.scene import expr, model
from ocp_elastica.transcription.mesh import Mesh

TEXTS = ["2*x", "m0**2/(2*EI) - sqrt(f1**2 + f2**2) + (f1 if front == 'anchored' else 0)", "3", "2.5e-3*x + 1",
         "theta0 is None and m0 != 0", "-1 + x**-2", "[1, 2.5, x]", "(1, 2)", "True + 1", "None", "'a' if x else 'b'",
         "min(x, 2) + max(1, y) + atan2(3, 4)", "10**400", "1e999", "2 + 1e999", "9**9**9", "1j", "a.b", "f(x=1)",
         "2 + (lambda: 1)()"]


def _reference(text: str):
    """expr._compiled as it was: the whitelist walk, then _Floats and fix_missing_locations on the tree."""
    tree = copy.deepcopy(ast.parse(text.strip(), mode="eval"))
    for node in ast.walk(tree):
        if not isinstance(node, expr._ALLOWED):
            raise ExpressionError(f"unsupported syntax {type(node).__name__} in {expr.show(text)}")
        if isinstance(node, ast.Call) and (not isinstance(node.func, ast.Name) or node.keywords):
            raise ExpressionError(f"unsupported call in {expr.show(text)}; allowed: {', '.join(sorted(expr._FUNCS))}")
        if isinstance(node, ast.Constant) and not (node.value is None or isinstance(node.value, (int, float, str))):
            raise ExpressionError(f"unsupported constant in {expr.show(text)}")
    return compile(ast.fix_missing_locations(expr._Floats(text).visit(tree)), "<expression>", "eval")


def _outcome(fn, text):
    try:
        code = fn(text)
    except ExpressionError as exc:
        return ("error", str(exc))
    return ("code", code.co_code, code.co_consts, tuple(type(c) for c in code.co_consts), code.co_names)


@pytest.mark.parametrize("text", TEXTS)
def test_compiled_is_the_transformers_code(text):
    expr._compiled.cache_clear()
    expr._parsed.cache_clear()
    assert _outcome(expr._compiled, text) == _outcome(_reference, text)


def test_compiled_values_are_floats():
    """Integer literals evaluate as floats (2**0.5 would differ from an integer power otherwise; 7/2 is 3.5)."""
    v = expr.evaluate("7/2 + 2**3", {})
    assert v == 11.5 and isinstance(v, float)
    assert math.isclose(expr.evaluate("x**2", {"x": 3}), 9.0, rel_tol=0, abs_tol=0)


def _point_by_point(asm, J, i):
    """Assembly._phase_energy of a fixed phase as it was: the densities summed at the 8 Gauss points always."""
    fns = asm.densities.get(i, [])
    L, s0 = asm.geometry.lengths[i], asm.geometry.starts[i]
    dens = terms._total(0.0, *(f(s0 + L * ca.DM(terms._GL_X), asm.angle(i), 0.0) for f in fns))
    dens = dens if isinstance(dens, (ca.SX, ca.MX)) else ca.SX(dens)
    for q, wg in enumerate(terms._GL_W):
        J = J + L * wg * (dens[q] if dens.numel() > 1 else dens)
    return J


@pytest.mark.parametrize("name", ["peel", "armscale", "adhered_compression"])
def test_vanishing_fixed_phase_energy_is_the_sum(name, monkeypatch):
    """Π and g of the whole SX graph with the vanishing fixed-phase sums skipped equal those summed point by point,
    as expressions and evaluated at random (x, p)."""
    scene = model.load(name)
    structure = configure(scene, scene.params({}))
    mesh = Mesh.uniform(3, 4)
    new = NLP(structure, mesh, structured=False)
    orig = terms.Assembly._phase_energy

    def old(self, J, i):
        if self.phases[i].kind == "free" or not self.densities.get(i):
            return orig(self, J, i)
        return _point_by_point(self, J, i)

    monkeypatch.setattr(terms.Assembly, "_phase_energy", old)
    ref = NLP(structure, mesh, structured=False)
    assert str(new.f) == str(ref.f) and str(new.g) == str(ref.g)
    rng = np.random.default_rng(3)
    fa = ca.Function("a", [new.x, new.p], [new.f, new.g])
    fb = ca.Function("b", [ref.x, ref.p], [ref.f, ref.g])
    for _ in range(5):
        x, p = rng.normal(size=new.nx), rng.uniform(0.5, 2.0, size=new.p.shape[0])
        for a, b in zip(fa(x, p), fb(x, p)):
            assert np.array_equal(np.array(a), np.array(b))


@pytest.mark.parametrize("name, intervals, degree", [("peel", 10, 6), ("armscale", 4, 8), ("heavy_column", 3, 5)])
def test_inline_graphs_are_the_lag_calls(name, intervals, degree):
    """fg and kkt built on the inlined per-interval graphs (IntervalNLP.inline) evaluate bitwise as the Functions
    built on a call of the `lag` Function (IntervalNLP.graph) did, unexpanded and expanded, at random points."""
    scene = model.load(name)
    nlp = NLP(configure(scene, scene.params({})), Mesh.uniform(intervals, degree))
    assert nlp.intervals is not None
    X, P, LAM = nlp._mx
    iv = nlp.intervals
    g0 = iv.graph(X, P, 1.0, ca.DM.zeros(nlp.ng), level=0)
    fg_ref = ca.Function("fg", [X, P], [g0["f"], g0["g"]])
    gr = iv.graph(X, P, 1.0, LAM)
    K = ca.blockcat([[gr["hess"], gr["jac"].T], [gr["jac"], ca.MX(nlp.ng, nlp.ng)]])
    kkt_ref = ca.Function("kkt", [X, LAM, P], [ca.vertcat(gr["grad"], gr["g"]), K])
    assert kkt_ref.sparsity_out(1) == nlp.kkt.sparsity_out(1)
    rng = np.random.default_rng(7)
    pairs = [(nlp.fg, fg_ref, 2), (nlp.kkt, kkt_ref, 3), (nlp.kkt.expand(), kkt_ref.expand(), 3)]
    for _ in range(4):
        x, lam = rng.normal(size=nlp.nx), rng.normal(size=nlp.ng)
        p = rng.uniform(0.5, 2.0, size=nlp.p.shape[0])
        for new, ref, nargs in pairs:
            args = (x, p) if nargs == 2 else (x, lam, p)
            for a, b in zip(new(*args), ref(*args)):
                assert np.array_equal(np.array(a), np.array(b))


@pytest.mark.parametrize("V0", [np.eye(4)[[1, 2, 3]], np.eye(5)[[0, 2, 4, 4]], np.array([[0.0, 1.0], [0.5, 0.5]]),
                                np.array([[0.0, 2.0], [1.0, 0.0]]), np.array([[1.0, 1.0], [0.0, 1.0]]),
                                np.array([[-0.0, 1.0], [1.0, 0.0]])])
def test_dense_selection_is_the_sparse_ones(V0):
    """intervals._dense_selection(V0) is terms._selection(csr_matrix(V0)): an index list for a node-picking operator,
    the same sparse DM otherwise."""
    import scipy.sparse

    from ocp_elastica.formulation import intervals

    a, b = intervals._dense_selection(V0), terms._selection(scipy.sparse.csr_matrix(V0))
    assert type(a) is type(b)
    if isinstance(a, list):
        assert a == b
    else:
        assert a.sparsity() == b.sparsity() and np.array_equal(np.array(a), np.array(b))


@pytest.mark.parametrize("points", [3, 8, 10])
def test_gauss_legendre_shared_is_numpys(points):
    """The cached Gauss–Legendre rule the transcriptions, radau() and the fixed phases read is numpy's leggauss."""
    from ocp_elastica.transcription import base
    from ocp_elastica.transcription.radau import radau

    xg, wg = np.polynomial.legendre.leggauss(points)
    cx, cw = base._leggauss(points)
    assert np.array_equal(xg, cx) and np.array_equal(wg, cw)
    if points == 8:
        assert np.array_equal(terms._GL_X, (xg + 1) / 2) and np.array_equal(terms._GL_W, wg / 2)
        sch = radau(6)  # its weights from leggauss(8): exact for the monomials of degree ≤ 2d − 2 = 10
        c = sch.nodes[1:]
        for m in range(11):
            assert abs(sch.weights @ c**m - 1.0 / (m + 1)) <= 1e-15


@pytest.mark.parametrize("text", [t for t in TEXTS if t != "a.b"] + ["sin(s) * EI + pi - x", "f1 if c == 'a' else w"])
def test_names_are_the_walks(text):
    """expr.names (collected by the size check's walk) is the set of free names an ast.walk of the tree finds."""
    expr._parsed.cache_clear()
    expr.names.cache_clear()
    tree = ast.parse(text, mode="eval")
    ref = frozenset(n.id for n in ast.walk(tree) if isinstance(n, ast.Name)
                    and n.id not in expr._FUNCS and n.id not in expr._CONSTS)
    assert expr.names(text) == ref


@pytest.mark.parametrize("text, message", [("[" + ",".join(["x"] * 450) + "]", "too large"),
                                           ("-" * 45 + "x", "nested too deeply")])
def test_size_limits_still_refused(text, message):
    expr._parsed.cache_clear()
    expr.names.cache_clear()
    with pytest.raises(ExpressionError, match=message):
        expr.names(text)


@pytest.mark.parametrize("family", ["radau", "lobatto"])
def test_values_basis_is_the_product_loop(family):
    """lagrange_basis(…, 0) (one reduction over all j) is bitwise the loop over j of the product formula, and
    interpolates: Σ_j ℓ_j(x) t_j^m = x^m for m ≤ d (to round-off)."""
    from ocp_elastica.transcription import base
    from ocp_elastica.transcription.mesh import families

    rng = np.random.default_rng(11)
    for d in range(1 if family == "radau" else 2, 13):
        sch = families()[family].local_rule(d)
        for x in (rng.uniform(0.0, 1.0, 23), sch.nodes, np.array([0.25])):
            ref = np.empty((x.size, sch.nodes.size))
            for j in range(sch.nodes.size):
                others = [k for k in range(sch.nodes.size) if k != j]
                ref[:, j] = base._product_derivative(x, sch.nodes, others, 0) * sch.bary[j]
            out = base.lagrange_basis(sch, x)
            assert out.shape == ref.shape and np.array_equal(out, ref)
            for m in range(d + 1):
                assert np.max(np.abs(out @ sch.nodes**m - x**m)) <= 1e-11


def _old_lever_build(self, asm):
    """LeverLoads.build as it was: a lever density on every phase, vanishing levers included."""
    from ocp_elastica.formulation import loads as loads_mod

    loads, geo = asm.loads, asm.geometry
    if not loads.any:
        return
    for i in range(len(asm.phases)):
        before = i < geo.anchor
        asm.add_density(i, lambda s, th, dth, b=before, i=i: loads_mod._along(loads.lever(s, b, geo.ell),
                                                                             asm.tangent(i, th)))


@pytest.mark.parametrize("name", model.catalogue())
def test_vanishing_levers_leave_the_same_nlp(name, monkeypatch):
    """Skipping the lever density where Φ ≡ 0 (no end force on that side of the anchor, no weight) leaves Π and g
    the same expressions (whole graph) and fg, kkt the same values (per-interval graphs) at random points."""
    from ocp_elastica.formulation import intervals
    from ocp_elastica.formulation import loads as loads_mod

    scene = model.load(name)
    structure = configure(scene, scene.params({}))
    mesh = Mesh.uniform(3, 4)
    intervals._SHARED.clear()
    new = [NLP(structure, mesh, structured=s) for s in (False, True)]
    monkeypatch.setattr(loads_mod.LeverLoads, "build", _old_lever_build)
    intervals._SHARED.clear()
    ref = [NLP(structure, mesh, structured=s) for s in (False, True)]
    intervals._SHARED.clear()
    assert str(new[0].f) == str(ref[0].f) and str(new[0].g) == str(ref[0].g)
    rng = np.random.default_rng(5)
    for _ in range(3):
        x, lam = rng.normal(size=new[1].nx), rng.normal(size=new[1].ng)
        p = rng.uniform(0.5, 2.0, size=new[1].p.shape[0])
        for a, b in [(new[1].fg(x, p), ref[1].fg(x, p)), (new[1].kkt(x, lam, p), ref[1].kkt(x, lam, p))]:
            for u, v in zip(a, b):
                assert np.array_equal(np.array(u), np.array(v))
