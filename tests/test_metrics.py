"""The metrics on hand-made logs whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gufic_bench.metrics import compute
from gufic_bench.seam.runlog import RunLog

R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # tool z down


def edge_exit_log(n: int = 4000, dt: float = 1e-3, tau: float = 0.1, drop: float = 0.02) -> RunLog:
    """Tool down, pressing 10 N (plus 3 N of sliding friction along tool x) from 0.6 s; contact
    lost for good at 2.0 s, after which the TCP sinks by ``drop`` with time constant ``tau``."""
    t = np.arange(n) * dt
    contact = (t >= 0.6) & (t < 2.0)
    p = np.zeros((n, 3))
    p[:, 2] = np.where(t < 2.0, 0.0, -drop * (1 - np.exp(-(t - 2.0) / tau)))
    R = np.tile(R_DOWN, (n, 1, 1))
    f = np.zeros((n, 6))
    f[contact, 2] = 10.0
    f[contact, 0] = 3.0
    eye = np.tile(np.eye(6), (n, 1, 1))
    return RunLog(
        dt=dt, F_d=np.array([0, 0, 10.0, 0, 0, 0]), t=t, q=np.zeros((n, 6)), qd=np.zeros((n, 6)),
        tau=np.zeros((n, 6)), p=p, R=R, pd=np.zeros((n, 3)), Rd=R, f_m=f, wrench=f,
        contact=contact, port_wrench=f, J=eye, M=eye,
    )  # fmt: skip


def test_the_normal_force_error_leaves_out_sliding_friction():
    m = compute(edge_exit_log())
    after = np.arange(4000) * 1e-3 >= 1.1
    contact = after & (np.arange(4000) * 1e-3 < 2.0)
    # whole-vector error: 3 N of friction while in contact, 10 N once the tool is off the edge
    expect = math.sqrt((contact.sum() * 9.0 + (after & ~contact).sum() * 100.0) / after.sum())
    assert m["force_rmse_contact_n"] == pytest.approx(expect)
    expect_n = math.sqrt((after & ~contact).sum() * 100.0 / after.sum())
    assert m["force_normal_rmse_contact_n"] == pytest.approx(expect_n)


def test_contact_loss_metrics():
    m = compute(edge_exit_log())
    assert m["first_contact_s"] == pytest.approx(0.6) and m["contact_lost_s"] == pytest.approx(2.0)
    # the desired force points along tool z = world −z: the sink is travel beyond the loss point
    assert m["loss_overshoot_m"] == pytest.approx(0.02 * (1 - math.exp(-1.999 / 0.1)), rel=1e-9)
    # within 1 mm of the final error once 0.02 e^{−τ/0.1} < 0.001 (final error ≈ 0.02)
    assert m["loss_settle_s"] == pytest.approx(0.1 * math.log(20.0), abs=2e-3)


def test_no_loss_metrics_while_contact_lasts_to_the_end():
    log = edge_exit_log()
    log.contact[:] = log.t >= 0.6
    m = compute(log)
    assert math.isnan(m["contact_lost_s"]) and math.isnan(m["loss_overshoot_m"])
    assert math.isnan(m["loss_settle_s"])


def test_chatter_is_not_a_loss():
    """Contact in one step out of 25 to the end (MuJoCo's published model chatters so)."""
    log = edge_exit_log()
    k = np.arange(len(log.t))
    log.contact[:] = (log.t >= 0.6) & (k % 25 == 0)
    assert math.isnan(compute(log)["contact_lost_s"])
