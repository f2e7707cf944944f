"""The 3-vector tuple forms of gufic_bench.maths.se3 compute the same bits as the array forms,
and so do the law helpers written with them (velocity_field, f_G, Ad_inv_relative): each is
compared, exactly, with the array formula it replaced (docs/speed.md, "Allocations")."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from gufic_bench.maths import se3
from gufic_bench.maths.fields import velocity_field
from gufic_bench.maths.se3 import cross, mvec, tmul, tvec, vee_skew
from tests.strategies import pose, twist, vec3

matrix3 = st.lists(st.floats(-3.0, 3.0), min_size=9, max_size=9).map(
    lambda x: np.array(x).reshape(3, 3)
)


def same(a, b) -> bool:
    return np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float))


@given(vec3, vec3, st.floats(-5.0, 5.0), matrix3)
def test_tuple_forms_equal_the_array_forms(a, b, k, A):
    assert same(se3.vec3(np.r_[a, b], 3), b)
    assert same(se3.add3(a, b), a + b)
    assert same(se3.sub3(a, b), a - b)
    assert same(se3.scale3(k, a), k * a)
    assert same(se3.cross3(a, b), cross(a, b))
    assert same(se3.mvec3(A, a), mvec(A, a))
    assert same(se3.tvec3(A, a), tvec(A, a))
    assert same(se3.vee_skew3(A), vee_skew(A))
    out = np.zeros(6)
    se3.put3(out, 3, a)
    assert same(out, np.r_[0.0, 0.0, 0.0, a])


def _velocity_field_arrays(R, p, V, R_d, p_d, V_db, dV_db, k):
    """velocity_field as it was written with arrays (every temporary allocated)."""
    Q = tmul(R_d, R)
    e_p = tvec(R, p - p_d)
    v, w = V[:3], V[3:]
    a = tvec(Q, V_db[:3])
    w_s = tvec(Q, V_db[3:])
    v_s = a - cross(e_p, w_s)
    b = tvec(Q, dV_db[:3])
    c = tvec(Q, dV_db[3:])
    dv_s = b - cross(e_p, c) - cross(w, v_s) - cross(v, w_s)
    dw_s = c - cross(w, w_s)
    e_R = vee_skew(Q)
    tr = Q[0, 0] + Q[1, 1] + Q[2, 2]
    w_d = V_db[3:]
    de_R = tr * (w - w_d) - tvec(Q, w) + mvec(Q, w_d)
    de_p = v - cross(w, e_p) - a
    Vd = np.r_[v_s - k * e_p, w_s - k * e_R]
    dVd = np.r_[dv_s - k * de_p, dw_s - k * de_R]
    return Vd, dVd, np.r_[e_p, e_R]


@given(pose(), pose(), twist, twist, twist, st.floats(-3.0, 3.0))
def test_velocity_field_same_bits_as_the_array_form(g, gd, V, Vdb, dVdb, k):
    (R, p), (R_d, p_d) = g, gd
    got = velocity_field(R, p, V, R_d, p_d, Vdb, dVdb, k)
    want = _velocity_field_arrays(R, p, V, R_d, p_d, Vdb, dVdb, k)
    for x, y in zip(got, want, strict=True):
        assert same(x, y)


@given(pose(), pose(), vec3, vec3, twist)
def test_f_G_and_Ad_inv_relative_same_bits_as_the_array_forms(g, gd, kp, kR, V):
    (R, p), (R_d, p_d) = g, gd
    Q = tmul(R_d, R)
    f = se3.f_G(R, p, R_d, p_d, kp, kR)
    assert same(f[:3], tvec(Q, kp * tvec(R_d, p - p_d)))
    d = tvec(R_d, p - p_d)
    w = mvec(Q, V[3:])
    assert same(se3.Ad_inv_relative(R, p, R_d, p_d, V), np.r_[mvec(Q, V[:3]) + cross(d, w), w])
