"""The numerics layer: roots, marches, the tangent's storage, and the continuation on it."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp

from skfsi.checks import ConvergenceError
from skfsi.numerics import (
    DENSE,
    SPARSE,
    Sample,
    Tolerance,
    bracketed_root,
    locate,
    march,
    parabola_vertex,
    parabolic_maximum,
    secant,
)
from skfsi.numerics.continuation import follow, limit_points
from skfsi.shell import CapModel
from skfsi.shell.banded import ALGEBRA, BW, dense


def _sample(f, x):
    return Sample(x, f(x))


def cubic(x):
    return x**3 - 2.0


@pytest.mark.parametrize("method", ["illinois", "bisect"])
def test_bracketed_root_to_its_tolerance(method):
    calls = []

    def evaluate(x, near):
        calls.append((x, near.x))
        return cubic(x)

    root = bracketed_root(
        evaluate, _sample(cubic, 0.0), _sample(cubic, 2.0), Tolerance(xtol=1e-12), method=method
    )
    assert root.x == pytest.approx(2.0 ** (1 / 3), abs=1e-11)
    # Illinois is superlinear; bisection halves a bracket of 2 to 1e-12 in ~41 steps
    assert root.evaluations <= (12 if method == "illinois" else 42)
    # each evaluation is handed the sample nearest to it (the start of the next solve)
    for x, near in calls[1:]:
        assert abs(near - x) <= max(abs(0.0 - x), abs(2.0 - x))


def test_bracketed_root_stops_on_ftol_and_on_the_callers_test():
    a, b = _sample(cubic, 0.0), _sample(cubic, 2.0)
    r = bracketed_root(lambda x, near: cubic(x), a, b, Tolerance(ftol=1e-3))
    assert abs(r.f) <= 1e-3
    spans = []

    def done(lo, hi):
        spans.append(abs(hi.x - lo.x))
        return abs(hi.x - lo.x) < 0.1

    r = bracketed_root(lambda x, near: cubic(x), a, b, Tolerance(done=done), method="bisect")
    assert spans[-1] < 0.1 and all(s >= 0.1 for s in spans[:-1])


def test_bracketed_root_carries_data_and_steps_around_inadmissible_points():
    def evaluate(x, near):
        if 1.0 < x < 1.2:  # inadmissible: the search must bisect around it
            return None
        return cubic(x), {"x": x, "from": near.x}

    r = bracketed_root(evaluate, _sample(cubic, 0.0), _sample(cubic, 2.0), Tolerance(xtol=1e-12))
    assert r.data["x"] == r.x
    assert r.x == pytest.approx(2.0 ** (1 / 3), abs=1e-11)


def test_bracketed_root_fallback_and_errors():
    a, b = _sample(cubic, 0.0), _sample(cubic, 2.0)

    def failing(x, near):
        raise ConvergenceError("solve", "no equilibrium", x)

    r = bracketed_root(
        failing,
        a,
        b,
        Tolerance(xtol=1e-12),
        errors=(ConvergenceError,),
        on_error=lambda lo, hi, exc: pytest.importorskip("skfsi.numerics").Root(
            Sample(0.5 * (lo.x + hi.x), math.nan), 0
        ),
    )
    assert not r.converged and r.x == 1.0 and r.evaluations == 1
    with pytest.raises(ConvergenceError, match="no equilibrium"):
        bracketed_root(failing, a, b, Tolerance(xtol=1e-12))
    with pytest.raises(ValueError, match="does not change sign"):
        bracketed_root(lambda x, near: 1.0, Sample(0.0, 1.0), Sample(1.0, 2.0), Tolerance())
    with pytest.raises(ConvergenceError, match="no convergence in 3 evaluations"):
        bracketed_root(lambda x, near: cubic(x), a, b, Tolerance(max_iter=3), method="bisect")


def test_secant_and_its_failure():
    def f(x):
        return math.cos(x) - x

    r = secant(lambda x, near: f(x), _sample(f, 0.0), _sample(f, 1.0), Tolerance(ftol=1e-14))
    assert r.x == pytest.approx(0.7390851332151607, abs=1e-13)
    with pytest.raises(ConvergenceError, match="equal values"):
        secant(lambda x, near: 1.0, Sample(0.0, 1.0), Sample(1.0, 1.0), Tolerance())


def test_parabola_vertex_is_exact_on_a_parabola():
    def f(x):
        return -3.0 * (x - 0.7) ** 2 + 2.5

    v = parabola_vertex(*(_sample(f, x) for x in (0.1, 0.5, 1.3)))
    assert v.x == pytest.approx(0.7, abs=1e-14)
    assert v.f == pytest.approx(2.5, abs=1e-14)
    assert v.curvature == pytest.approx(-6.0, rel=1e-12)
    assert parabola_vertex(Sample(0, 0), Sample(1, 1), Sample(2, 2)) is None


def test_march_finds_the_first_event_and_locate_refines_it():
    # state = (x, sin x); events: sin x crossing zero, and its maximum (slope cos x)
    def at(x, prev):
        return (x, math.sin(x), math.cos(x))

    m = march(at, np.linspace(0.3, 7.0, 12), {"zero": lambda s: s[1], "max": lambda s: s[2]})
    assert [e.name for e in m.events] == ["max"]  # it stops at the first one
    e = m.first("max")
    assert e.a.x < math.pi / 2 < e.b.x and m.x[-1] == e.b.x
    r = locate(e, at, lambda s: s[2], Tolerance(xtol=1e-12))
    assert r.x == pytest.approx(math.pi / 2, abs=1e-11) and r.data[1] == pytest.approx(1.0)
    m = march(
        at,
        np.linspace(0.3, 7.0, 12),
        {"zero": lambda s: s[1], "max": lambda s: s[2]},
        stop=["zero"],
    )
    assert [e.name for e in m.events] == ["max", "zero"]
    assert locate(m.first("zero"), at, lambda s: s[1], Tolerance(xtol=1e-12)).x == (
        pytest.approx(math.pi, abs=1e-11)
    )


def _banded(n, seed=0):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) + 20 * np.eye(n)
    i, j = np.indices((n, n))
    A[np.abs(i - j) > BW] = 0.0
    K = np.zeros((2 * BW + 1, n))
    K[BW + i[np.abs(i - j) <= BW] - j[np.abs(i - j) <= BW], j[np.abs(i - j) <= BW]] = A[
        np.abs(i - j) <= BW
    ]
    return A, K


def test_the_three_storages_agree():
    A, K = _banded(30)
    free = np.arange(2, 30)
    b = np.arange(30.0)
    forms = {"dense": (DENSE, A), "sparse": (SPARSE, sp.csc_matrix(A)), "banded": (ALGEBRA, K)}
    for name, (alg, M) in forms.items():
        assert np.allclose(alg.dense(M), A, atol=0), name
        assert np.array_equal(alg.row(M, 5), A[5]), name
        assert np.array_equal(alg.column(M, 7), A[:, 7]), name
        P = A.copy()
        P[4, :] = P[:, 4] = 0.0
        P[4, 4] = 1.0
        assert np.array_equal(alg.dense(alg.pinned(M, 4)), P), name
        S = A + np.diag(np.where(np.isin(np.arange(30), free), 0.5, 0.0))
        assert np.allclose(alg.dense(alg.shifted(M, free, 0.5)), S, rtol=0, atol=1e-15), name
        assert np.allclose(alg.solve(M, b), np.linalg.solve(A, b), rtol=1e-12), name
    singular = np.zeros((3, 3))
    assert np.all(np.isnan(DENSE.solve(singular, np.ones(3))))
    assert np.all(np.isnan(SPARSE.solve(sp.csc_matrix(np.diag([1.0, 0.0, 1.0])), np.ones(3))))


class SparseCap:
    """A loaded cap whose tangent is handed to the continuation as a scipy sparse matrix."""

    algebra = SPARSE

    def __init__(self, model):
        self.model = model

    def evaluate(self, q, lam, tangent=True):
        r, g, K = self.model.evaluate(q, lam, tangent)
        return r, g, (sp.csc_matrix(dense(K)) if K is not None else None)

    def solve(self, K, b):
        return SPARSE.solve(K, b)

    def __getattr__(self, name):
        return getattr(self.model, name)


def test_continuation_does_not_depend_on_the_tangents_storage():
    """The shell's fold followed with its banded tangent and with the same tangent sparse."""
    model = CapModel(theta=math.radians(30), h_over_R=0.0153, nu=0.5, elements=24)
    found = {}
    for name, problem in (("banded", model), ("sparse", SparseCap(model))):
        path = follow(problem, 0.3, steps=12)
        (_, lim), *_ = limit_points(problem, path)
        found[name] = lim
    assert found["sparse"].lam == pytest.approx(found["banded"].lam, rel=1e-10)
    assert found["sparse"].w == pytest.approx(found["banded"].w, abs=1e-7)


def test_parabolic_maximum_refines_to_the_flat_top_and_reports_a_failed_evaluation():
    def f(x):
        return math.cos(x - 0.3)  # maximum 1 at 0.3

    def evaluate(x, near):
        return f(x), x

    a, b, c = (Sample(x, f(x), x) for x in (-0.5, 0.2, 0.9))
    r = parabolic_maximum(evaluate, a, b, c, rtol=1e-12)
    # at a maximum f is flat: a gain below 1e-12 leaves x within ~sqrt(2e-12) of it
    assert r.f == pytest.approx(1.0, abs=1e-12)
    assert r.x == pytest.approx(0.3, abs=3e-6)
    told = []

    def failing(x, near):
        raise ConvergenceError("solve", "failed")

    r = parabolic_maximum(
        failing,
        a,
        b,
        c,
        rtol=1e-12,
        errors=(ConvergenceError,),
        on_error=lambda exc, v, best: told.append((v.x, best.x)),
    )
    assert r.sample is b and len(told) == 1 and told[0][1] == b.x and a.x < told[0][0] < c.x


def test_ramp_brackets_the_threshold_by_bisection_of_a_predicate():
    """The paper's protocol on the numerics layer: a march to the first failure, then
    a fixed number of bisections (here of a predicate whose threshold is known)."""
    threshold, step, n = 0.737, 0.2, 6

    def level(lam, near=None):
        return (1.0 if lam < threshold else -1.0), lam

    m = march(
        lambda lam, prev: lam, step * np.arange(0, 101), {"snapped": lambda lam: level(lam)[0]}
    )
    e = m.first("snapped")
    assert e.a.x < threshold < e.b.x
    r = bracketed_root(level, e.a, e.b, Tolerance(xtol=1.5 * step / 2**n), method="bisect")
    lo, hi = r.bracket[0].x, r.bracket[1].x
    assert r.evaluations == n and lo < threshold < hi
    assert hi - lo == pytest.approx(step / 2**n, rel=1e-9)


def test_a_convergence_error_crosses_a_process_boundary_as_itself():
    """A worker's failure reaches a process pool as itself: pickled by its arguments (the
    default pickled the message alone and failed to rebuild, breaking the pool)."""
    import pickle

    from skfsi.coupling.coupled import CouplingError, LipContact

    for cls in (ConvergenceError, CouplingError):
        e = cls("load control, step 3", "no convergence", 0.5, [1e-3, 1e-4])
        f = pickle.loads(pickle.dumps(e))
        assert type(f) is cls and str(f) == str(e)
        assert (f.where, f.why, f.load, f.history) == (e.where, e.why, 0.5, [1e-3, 1e-4])
    # a subclass with arguments of its own (the base's signature would not rebuild it)
    e = LipContact("open valve", "the rim reaches the lip", 0.25, gap=0.004, w=0.12)
    f = pickle.loads(pickle.dumps(e))
    assert type(f) is LipContact and str(f) == str(e)
    assert (f.where, f.load, f.gap, f.w) == ("open valve", 0.25, 0.004, 0.12)
