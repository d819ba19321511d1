"""Batched solves (ocp_elastica.solve_batch): every point of a small grid against the single solve, against
the peel's quadrature and shooting, the fallback to the single solve, the sweep's batch path."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

import ocp_elastica as oe
from ocp_elastica.errors import SceneError, SolveError
from ocp_elastica.solvers.newton import KKT_TOL
from ocp_elastica.sweep import parse_axis, sweep
from ocp_elastica.validation.references import peel_f1_range, peel_quadrature, peel_shooting

BASE = {"f2": -1.0, "w": 6.0}
MESH = oe.Mesh.uniform(4, 6)
M0 = (-4.0, -3.5, -3.0)
F1 = (-5.0, -4.5, -4.0, -3.5, -3.0)
LINES = [[{"m0": m, "f1": f} for f in F1] for m in M0]


@pytest.fixture(scope="module")
def result():
    return oe.solve_batch("peel", LINES, BASE, mesh=MESH)


def _single(params):
    return oe.solve("peel", dict(BASE, **params), mesh=MESH, vary=("f1", "m0"))


def test_every_point_agrees_with_the_single_solve(result):
    """θ nodes, free boundary, end angles, energy and multipliers to 1e-10 against a cold single solve; the
    certificate's fields as the single solve's (KKT residual under KKT_TOL, the same estimate to its size)."""
    assert len(result) == 15 and result.failed == 0
    assert result.batched >= 12  # all but the one cold solve and a few lane starts
    flat = [p for line in LINES for p in line]
    for k, p in enumerate(flat):
        sol, ref = result.solutions[k], _single(p)
        assert sol.params == ref.params
        assert np.max(np.abs(sol.x - ref.x)) <= 1e-10 and np.max(np.abs(sol.lam - ref.lam)) <= 1e-10
        assert abs(sol.free["gamma"] - ref.free["gamma"]) <= 1e-10
        assert abs(sol.theta0 - ref.theta0) <= 1e-10 and abs(sol.energy - ref.energy) <= 1e-10
        c, cr = sol.certificate, ref.certificate
        assert c.kkt_residual <= KKT_TOL and math.isfinite(c.error_estimate)
        assert c.error_estimate == max(c.discretization, c.roundoff)
        assert abs(c.discretization - cr.discretization) <= 1e-3 * cr.discretization + 1e-14
        assert set(c.roundoff_moves) == set(cr.roundoff_moves)
        # the round-off part follows the residual each Newton run happened to reach (both ~1e-13 here)
        assert 0 < c.roundoff <= 1e-11 and abs(c.error_estimate - cr.error_estimate) <= 1e-3 * cr.error_estimate + 1e-12
        if result.starts[k] == "batch":
            assert c.method == "stationary" and c.status == "converged" and c.iterations >= 0


def test_points_against_the_quadrature_and_shooting(result):
    """γ and θ(0) of (4.201)₁ + (4.203) (quadrature) and of solve_ivp shooting to 1e-9."""
    flat = [p for line in LINES for p in line]
    for k in (0, 7, 14):
        p, sol = flat[k], result.solutions[k]
        for ref in (peel_quadrature(p["f1"], BASE["f2"], BASE["w"], p["m0"]),
                    peel_shooting(p["f1"], BASE["f2"], BASE["w"], p["m0"], guess=(sol.theta0, sol.free["gamma"]))):
            assert abs(sol.free["gamma"] - ref["gamma"]) <= 1e-9 and abs(sol.theta0 - ref["theta0"]) <= 1e-9


def test_records_are_the_single_solves(result):
    rec, ref = result.record(3, stability=False), _single(LINES[0][3]).record(stability=False)
    assert rec["status"] == "ok" and rec["start"] in ("batch", "warm", "cold")
    assert set(ref) <= set(rec)
    assert abs(rec["free"]["gamma"] - ref["free"]["gamma"]) <= 1e-10
    assert np.allclose(rec["rl"], ref["rl"], atol=1e-10) and rec["certificate"]["kkt_residual"] <= KKT_TOL
    s = result.summary()
    assert s["points"] == 15 and s["batched"] + s["fallbacks"] + sum(x == "refused" for x in result.starts) == 15


def test_failing_points_among_good_ones_say_what_the_single_solve_says():
    """Outside the admissible f1 range of Fig. 4.29 (at both ends): failed, with the single solve's message;
    the good points around them solved."""
    m0 = -3.0
    lo, hi = peel_f1_range(BASE["f2"], BASE["w"], m0)
    f1s = [lo - 0.5, lo + 0.3, 0.5 * (lo + hi), hi - 0.3, hi + 0.4, hi + 1.0]
    res = oe.solve_batch("peel", [{"m0": m0, "f1": f} for f in f1s], BASE, mesh=MESH)
    for k, f in enumerate(f1s):
        params = dict(BASE, m0=m0, f1=f)
        if lo < f < hi:
            assert res.solutions[k] is not None and res.messages[k] == ""
            ref = peel_quadrature(f, BASE["f2"], BASE["w"], m0)
            assert abs(res.solutions[k].free["gamma"] - ref["gamma"]) <= 1e-9
            continue
        assert res.solutions[k] is None
        with pytest.raises((SceneError, SolveError)) as exc:
            oe.solve("peel", params, mesh=MESH, vary=("f1", "m0"))
        assert res.messages[k] == " ".join(str(exc.value).split())
        assert res.record(k)["status"] == "failed" and res.record(k)["message"] == res.messages[k]


def test_fallback_to_the_single_solve_is_counted():
    """With no batched Newton step allowed every point but the lane start falls back to the single solve,
    with the same answers; with an unreachable error_tol every point fails as the single solve does."""
    line = [{"m0": -3.5, "f1": f} for f in (-4.0, -3.9, -3.8)]
    res = oe.solve_batch("peel", line, BASE, mesh=MESH, maxiter=0)
    assert res.batched == 0 and res.fallbacks == 3 and res.starts == ["cold", "warm", "warm"]
    for k, p in enumerate(line):
        assert abs(res.solutions[k].free["gamma"] - _single(p).free["gamma"]) <= 1e-10
    strict = oe.solve_batch("peel", line, BASE, mesh=MESH, error_tol=1e-17)
    assert strict.failed == 3 and strict.batched == 0
    for k, p in enumerate(line):
        with pytest.raises(SolveError) as exc:
            oe.solve("peel", dict(BASE, **p), mesh=MESH, vary=("f1", "m0"), error_tol=1e-17)
        assert strict.messages[k] == " ".join(str(exc.value).split()) and "error_tol" in strict.messages[k]


def test_refused_and_malformed_input():
    res = oe.solve_batch("peel", [{"f1": -4.0, "m0": -3.0}, {"w": -1.0, "f1": -4.0, "m0": -3.0}], BASE, mesh=MESH)
    assert res.starts[1] == "refused" and "w" in res.messages[1] and res.solutions[0] is not None
    with pytest.raises(SceneError, match="points"):
        oe.solve_batch("peel", [1.0, 2.0], BASE)


def test_sweep_batch_path_gives_the_point_by_point_records():
    axes = [parse_axis("m0=-4:-3:2"), parse_axis("f1=-7:0:8")]
    batched = sweep("peel", axes, BASE, intervals=4, degree=6, stability=False, workers=1)
    serial = sweep("peel", axes, BASE, intervals=4, degree=6, stability=False, workers=1, batch=False)
    assert len(batched) == len(serial) == 16
    for a, b in zip(batched, serial):
        assert a["status"] == b["status"] and a["message"] == b["message"] and a.keys() == b.keys()
        if a["status"] == "ok":
            for key in ("gamma", "theta0", "thetal", "energy"):
                assert abs(a[key] - b[key]) <= 1e-10
            assert a["error_estimate"] <= 1e-6 and a["start"] in ("cold", "warm")


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_compiled_evaluation_agrees(tmp_path, monkeypatch):
    monkeypatch.setenv("OCP_ELASTICA_CACHE", str(tmp_path))
    mesh = oe.Mesh.uniform(2, 4)
    line = [{"m0": -3.5, "f1": f} for f in (-4.0, -3.9, -3.8, -3.7)]
    vm = oe.solve_batch("peel", line, BASE, mesh=mesh)
    cc = oe.solve_batch("peel", line, BASE, mesh=mesh, compiled=True)
    assert list(tmp_path.glob("*.so"))
    for a, b in zip(vm.solutions, cc.solutions):
        assert np.max(np.abs(a.x - b.x)) <= 1e-12 and abs(a.error_estimate - b.error_estimate) <= 1e-12


def _stack(result):
    """The fixture's points as stacks: their NLP, [x, λ] (B, n) and parameter vectors (B, np)."""
    nlp = result.solutions[0].nlp
    Z = np.array([np.concatenate([s.x, s.lam]) for s in result.solutions])
    PV = np.array([nlp.pvec(s.params) for s in result.solutions])
    return nlp, Z, PV


def test_residual_alone_and_round_off_columns_of_the_batched_newton(result):
    """The residual-only evaluation is the KKT residual of the single solve's evaluation (nlp.eval_kkt); from
    perturbed starts the batched Newton returns the equilibria to 1e-10, K⁻¹E for the reported rows of a
    K within the last step of the solution: against numpy's solve with K evaluated at the solution, 1e-6."""
    from ocp_elastica.solvers import batch

    nlp, Z, PV = _stack(result)
    start = Z + 1e-4 * np.cos(np.arange(Z.size)).reshape(Z.shape)
    r_alone = batch.residual_batch(nlp, start, PV)
    for b in range(len(Z)):
        r_single, _ = nlp.eval_kkt(start[b, : nlp.nx], start[b, nlp.nx :], PV[b])
        assert np.max(np.abs(r_alone[b] - np.ravel(r_single))) <= 1e-13
    rows = batch._reported(nlp)[0]
    Zn, ev, norm, its = batch.newton_batch(nlp, start, PV, tol=batch.NEWTON_TOL, rows=rows)
    assert np.all(norm <= 1e-12) and np.all(its >= 2) and np.max(np.abs(Zn - Z)) <= 1e-10
    E = np.zeros((Z.shape[1], len(rows)))
    E[rows, np.arange(len(rows))] = 1.0
    for b in range(len(Z)):
        _, K = nlp.eval_kkt(Zn[b, : nlp.nx], Zn[b, nlp.nx :], PV[b])
        Y = np.linalg.solve(np.asarray(K.todense() if hasattr(K, "todense") else K), E)
        assert np.max(np.abs(ev["Y"][b] - Y)) <= 1e-6 * np.max(np.abs(Y))
        assert np.max(np.abs(ev["r"][b] - batch.residual_batch(nlp, Zn[b : b + 1], PV[b : b + 1])[0])) == 0.0


def test_batched_round_off_part_is_the_single_estimate(result):
    """The batch's round-off part (K of the last Newton step) against certificate._roundoff_estimate, which
    evaluates K at the solution itself: the same to 1e-6 relative at every point."""
    from ocp_elastica.solvers.certificate import _roundoff_estimate

    for sol in result.solutions:
        worst, moves = _roundoff_estimate(sol.nlp, sol)
        assert abs(sol.certificate.roundoff - worst) <= 1e-6 * worst
        assert moves.keys() == sol.certificate.roundoff_moves.keys()


def test_predicted_companion_offsets_give_the_same_companions(result):
    """The companion's Newton from the lane's predicted offset finds the equilibrium it finds from the
    transferred point (to 1e-12), in one step or none; a nan offset row starts from the transferred point."""
    from ocp_elastica.solvers import batch
    from ocp_elastica.solvers.cache import get_nlp

    nlp, Z, PV = _stack(result)
    cnlp = get_nlp(nlp.structure, nlp.mesh.companion())
    X, Lam, res = Z[:, : nlp.nx], Z[:, nlp.nx :], np.full(len(Z), 1e-13)
    Xc, _, ok, offsets = batch._companion(nlp, cnlp, X, Lam, PV, res)
    assert ok.all() and np.all(np.isfinite(offsets))
    shift = offsets * (1 + 1e-3 * np.sin(np.arange(offsets.size)).reshape(offsets.shape))  # a near prediction
    shift[0] = np.nan
    calls = []
    real = batch.newton_batch
    try:
        batch.newton_batch = lambda *a, **k: calls.append(len(a[1])) or real(*a, **k)
        Xs, _, oks, _ = batch._companion(nlp, cnlp, X, Lam, PV, res, shift)
    finally:
        batch.newton_batch = real
    assert oks.all() and np.max(np.abs(Xs - Xc)) <= 1e-12
    assert sum(calls) <= 1  # Newton iterations only where the start is not already within one step (row 0)
