"""An independent oracle of GUFIC and GIC: the paper's equations (Seo et al., IFAC 2026, eq. 2-18)
in the plainest matrix form, for the tests.

It owes the package nothing: it imports only the snapshot type (``RobotState``) from gufic_bench
and works on 4x4 homogeneous matrices, 6x6 adjoints, ``np.linalg.inv`` and scipy's ``expm``. The
desired motion comes in as numbers (g_d, V_d^b, V̇_d^b at t), the options as a plain mapping.
Where the paper is silent, the choices are stated here, each once:

* the F/T filter: a 2nd-order low-pass ÿ + 2ζω ẏ + ω² y = ω² u, exact zero-order hold; the law
  reads (y, ẏ) from before this step's update and feeds it this step's raw wrench afterwards;
* the PID's integral and the tanks advance by explicit Euler after the step (x ← x + ẋ dt: the
  paper writes the tanks' dynamics for x); the set-point by g_d' ← g_d' exp(dt (V_d^b)'^);
* V_d's ζ term descends the error function (V_d = V_d* − ζ e_G): the printed +ζ∇₁Ψ ascends;
* k̇ = (1 − γ_i) (dα_i/dT_i) Ṫ_i, the derivative of k = γ_i + α_i(1 − γ_i) where it exists;
* the published implementation's extras, when asked for: the proportional term on the measured
  wrench, the integrand's Gaussian gate and clamp, the direction shaping ρ (its rule as the
  package documents it), the impedance tank's dissipation cap, and the joint-space bias
  C(q, q̇)q̇ + g(q) in place of C̃V_d' + G̃.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from scipy.linalg import expm

from gufic_bench.seam.backend import RobotState

#: The paper's law as printed (``paper``) and the published implementation's (``published``).
PAPER = {"p_on_measurement": False, "gate_width": 0.0, "clamp": 0.0, "shaping": False,
         "shaping_p": 0.03, "shaping_r": 0.05, "cap": 0.0, "cap_replacement": 0.1,
         "torque": "exact", "setpoint": "nominal", "scale_rate": True}  # fmt: skip
PUBLISHED = PAPER | {"p_on_measurement": True, "gate_width": 5.0, "clamp": 50.0, "shaping": True,
                     "cap": 10.0, "torque": "bias", "setpoint": "initial_pose",
                     "scale_rate": False}  # fmt: skip


def hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def vee(W):
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def hat6(V):
    X = np.zeros((4, 4))
    X[:3, :3], X[:3, 3] = hat(V[3:]), V[:3]
    return X


def vee6(X):
    return np.concatenate((X[:3, 3], vee(X[:3, :3])))


def homogeneous(R, p):
    g = np.eye(4)
    g[:3, :3], g[:3, 3] = R, p
    return g


def Ad(g):
    """Ad_g = [[R, p̂R], [0, R]] (eq. 3)."""
    R, p = g[:3, :3], g[:3, 3]
    out = np.zeros((6, 6))
    out[:3, :3], out[3:, 3:], out[:3, 3:] = R, R, hat(p) @ R
    return out


def e_G(g, gd):
    """The geometrically consistent error vector (eq. 14's ∇₁Ψ)."""
    R, p, Rd, pd = g[:3, :3], g[:3, 3], gd[:3, :3], gd[:3, 3]
    return np.concatenate((R.T @ (p - pd), vee(Rd.T @ R - R.T @ Rd)))


def f_G(g, gd, Kp, KR):
    """The elastic wrench (eq. 4)."""
    R, p, Rd, pd = g[:3, :3], g[:3, 3], gd[:3, :3], gd[:3, 3]
    return np.concatenate((R.T @ Rd @ Kp @ Rd.T @ (p - pd), vee(KR @ Rd.T @ R - R.T @ Rd @ KR)))


def potential(g, gd, Kp, KR):
    """P(g, g_d) (eq. 5)."""
    R, p, Rd, pd = g[:3, :3], g[:3, 3], gd[:3, :3], gd[:3, 3]
    return np.trace(KR @ (np.eye(3) - Rd.T @ R)) + 0.5 * (p - pd) @ Rd @ Kp @ Rd.T @ (p - pd)


def velocity_field(g, V, gd, Vdb, dVdb, zeta):
    """(V_d, V̇_d) of eq. 14 along ġ = gV̂, ġ_d = g_d V̂_d^b, in matrix form:
    V_d* = Ad_{g_ed}V_d^b, d/dt V̂_d* = g_ed (V̇_d^b)^ g_ed⁻¹ − [V̂, V̂_d*], and the rate of e_G
    from Ṙ = Rω̂, ṗ = Rv (and the same for g_d)."""
    ged = np.linalg.inv(g) @ gd
    Vs = Ad(ged) @ Vdb
    dVs = vee6(ged @ hat6(dVdb) @ np.linalg.inv(ged) - (hat6(V) @ hat6(Vs) - hat6(Vs) @ hat6(V)))
    R, p, Rd, pd = g[:3, :3], g[:3, 3], gd[:3, :3], gd[:3, 3]
    Rdot, pdot = R @ hat(V[3:]), R @ V[:3]
    Rd_dot, pd_dot = Rd @ hat(Vdb[3:]), Rd @ Vdb[:3]
    deG = np.concatenate((
        Rdot.T @ (p - pd) + R.T @ (pdot - pd_dot),
        vee(Rd_dot.T @ R + Rd.T @ Rdot - Rdot.T @ Rd - R.T @ Rd_dot),
    ))  # fmt: skip
    eG = e_G(g, gd)
    return Vs - zeta * eG, dVs - zeta * deG, eG


class Tank:
    """T = ½x² (eq. 8-12) with its switching functions."""

    def __init__(self, initial, lower, margin, upper):
        self.x, self.lower, self.margin, self.upper = math.sqrt(2 * initial), lower, margin, upper

    @property
    def T(self):
        return 0.5 * self.x**2

    def alpha(self):
        T, lo, d = self.T, self.lower, self.margin
        if T >= lo + d:
            return 1.0
        return 0.5 * (1 - math.cos((T - lo) / d * math.pi)) if T >= lo else 0.0

    def dalpha(self):
        T, lo, d = self.T, self.lower, self.margin
        return 0.5 * math.pi / d * math.sin((T - lo) / d * math.pi) if lo <= T < lo + d else 0.0

    def beta(self):
        return 1.0 if self.T <= self.upper else 0.0


class Filter:
    """The 2nd-order low-pass, exact ZOH by the matrix exponential of [[A, B], [0, 0]]."""

    def __init__(self, wn, zeta, dt):
        A = np.array([[0.0, 1.0, 0.0], [-wn * wn, -2 * zeta * wn, wn * wn], [0.0, 0.0, 0.0]])
        E = expm(A * dt)
        self.Phi, self.Gam = E[:2, :2], E[:2, 2]
        self.y, self.yd = np.zeros(6), np.zeros(6)

    def update(self, u):
        y = self.Phi[0, 0] * self.y + self.Phi[0, 1] * self.yd + self.Gam[0] * u
        yd = self.Phi[1, 0] * self.y + self.Phi[1, 1] * self.yd + self.Gam[1] * u
        self.y, self.yd = y, yd


class OracleGUFIC:
    """GUFIC, one call per control step. ``gains`` holds K_p, K_R, K_d (diagonals), zeta,
    force_kp/kd/ki, and the tanks as (initial, lower, margin, upper); ``F_d`` the desired
    wrench (TCP frame); ``filt`` (ω_n, ζ)."""

    def __init__(self, gains: Mapping, F_d, filt, dt, options: Mapping):
        self.o, self.dt, self.F_d = dict(options), dt, np.asarray(F_d, dtype=float)
        self.Kp, self.KR, self.Kd = (np.diag(gains[k]) for k in ("K_p", "K_R", "K_d"))
        self.zeta = gains["zeta"]
        self.kp, self.kd, self.ki = gains["force_kp"], gains["force_kd"], gains["force_ki"]
        self.tf, self.ti = Tank(*gains["force_tank"]), Tank(*gains["impedance_tank"])
        self.filter = Filter(*filt, dt)
        self.I = np.zeros(6)
        self.seen: set[str] = set()  # branches taken, for the tests' coverage checks

    def reset(self, s: RobotState, gd0):
        self.g_set = gd0.copy() if self.o["setpoint"] == "nominal" else homogeneous(s.R, s.p)

    def _shaping(self, eG, Fd):
        o, rho = self.o, np.ones(6)
        ep, eR = eG[:3], eG[3:]
        if ep @ Fd[:3] > 0:
            for i in range(3):
                w = o["shaping_p"]
                rho[i] = 0.5 * (1 + math.cos(math.pi * ep[i] / w)) if abs(ep[i]) <= w else 0.0
        if eR @ Fd[3:] > 0:
            n, w = np.linalg.norm(eR), o["shaping_r"]
            rho[3:] = 0.5 * (1 + math.cos(math.pi * n / w)) if n >= w else 0.0
        return rho

    def __call__(self, s: RobotState, gd, Vdb, dVdb):
        o, dt = self.o, self.dt
        f, fdot = self.filter.y, self.filter.yd  # F̄_e = −f (the wrench the tool exerts)
        g = homogeneous(s.R, s.p)
        J = s.J_b
        V = J @ s.qd
        Vd, dVd, eG = velocity_field(g, V, gd, Vdb, dVdb, self.zeta)

        # force PID (eq. 7), e_f = f − F_d
        Fd = self.F_d
        e_f = f - Fd
        Ff = (
            Fd - self.kp * (f if o["p_on_measurement"] else e_f) - self.kd * fdot - self.ki * self.I
        )
        gate = math.exp(-(e_f @ e_f) / o["gate_width"] ** 2) if o["gate_width"] > 0 else 1.0
        I_next = self.I + dt * gate * e_f
        if o["clamp"] > 0:
            I_next = np.clip(I_next, -o["clamp"], o["clamp"])
        if o["shaping"]:
            rho = self._shaping(eG, Fd)
            if (rho == 0).any():
                self.seen.add("rho=0")
            Ff = rho * Ff

        # force tank (eq. 9-10) on (V, F_f)
        Pf = V @ Ff
        gf = 1.0 if Pf < 0 else 0.0
        af, bf = self.tf.alpha(), self.tf.beta()
        self.seen |= {f"gamma_f={gf:g}", *(["beta_f=0"] if bf == 0 else []),
                      *(["alpha_f<1"] if af < 1 else [])}  # fmt: skip
        Ff1 = (gf + af * (1 - gf)) * Ff
        xf_dot = -bf / self.tf.x * gf * Pf + af / self.tf.x * (gf - 1) * Pf

        # impedance tank (eq. 11-13) on (V_d, −(F_f' + F_e))
        Pi = Vd @ (Ff1 - f)
        gi = 1.0 if Pi > 0 else 0.0
        ai, bi = self.ti.alpha(), self.ti.beta()
        self.seen |= {f"gamma_i={gi:g}", *(["beta_i=0"] if bi == 0 else []),
                      *(["alpha_i<1"] if ai < 1 else [])}  # fmt: skip
        k = gi + ai * (1 - gi)
        Vd1 = k * Vd
        e1 = V - Vd1
        D = e1 @ self.Kd @ e1
        if o["cap"] > 0 and D > o["cap"]:
            D = o["cap_replacement"]
        xi_dot = bi / self.ti.x * (gi * Pi + D) + ai / self.ti.x * (1 - gi) * Pi
        kdot = (1 - gi) * self.ti.dalpha() * self.ti.x * xi_dot if o["scale_rate"] else 0.0
        dVd1 = k * dVd + kdot * Vd

        # torque (eq. 18): T = J_bᵀ(F_f' + F_i')
        Ji = np.linalg.inv(J)
        Mt = Ji.T @ s.M @ Ji
        fG = f_G(g, self.g_set, self.Kp, self.KR)
        if o["torque"] == "exact":
            Ct = Ji.T @ (s.C - s.M @ Ji @ s.J_b_dot) @ Ji
            Gt = Ji.T @ (s.bias - s.C @ s.qd)
            Fi = Mt @ dVd1 + Ct @ Vd1 + Gt - fG - self.Kd @ e1
            tau = J.T @ (Ff1 + Fi)
        else:
            tau = J.T @ (Mt @ dVd1 + Ff1 - self.Kd @ e1 - fG) + s.bias

        # state updates: set-point (eq. 16), tanks, integral, filter
        ged1 = np.linalg.inv(g) @ self.g_set
        self.V_ref = Vd1
        self.g_set = self.g_set @ expm(hat6(dt * (np.linalg.inv(Ad(ged1)) @ Vd1)))
        self.tf.x += dt * xf_dot
        self.ti.x += dt * xi_dot
        self.I = I_next
        self.filter.update(s.wrench)
        return tau


class OracleGIC:
    """GIC (eq. 2) with the nominal g_d; ``torque`` "exact" (C̃V_d* + G̃) or "bias"."""

    def __init__(self, gains: Mapping, torque: str):
        self.Kp, self.KR, self.Kd = (np.diag(gains[k]) for k in ("K_p", "K_R", "K_d"))
        self.torque = torque

    def __call__(self, s: RobotState, gd, Vdb, dVdb):
        g, J = homogeneous(s.R, s.p), s.J_b
        V = J @ s.qd
        Vs, dVs, _ = velocity_field(g, V, gd, Vdb, dVdb, 0.0)
        Ji = np.linalg.inv(J)
        Mt = Ji.T @ s.M @ Ji
        F = -self.Kd @ (V - Vs) - f_G(g, gd, self.Kp, self.KR)
        if self.torque == "exact":
            Ct = Ji.T @ (s.C - s.M @ Ji @ s.J_b_dot) @ Ji
            Gt = Ji.T @ (s.bias - s.C @ s.qd)
            return J.T @ (Mt @ dVs + Ct @ Vs + Gt + F)
        return J.T @ (Mt @ dVs + F) + s.bias
