"""Measures the conic model of the velocity bound for issue 23 (design note:
`docs/design-planning-at-scale.md`) before it was built in Rust: a plain SQP (CasADi for
derivatives and the exact Lagrangian Hessian, eigenvalues mirrored, Clarabel for the
subproblems) whose subproblems keep the exact cone of each segment's velocity bound (the
Bernstein coefficients (1 - b0/V, 1 - b1/V, 1 - b2/V) of a quadratic nonnegative on [0, 1]: one
second-order cone of size 3 per segment, joint and side), started from IPOPT's solution of the
fixed-fraction relaxation, so it measures local convergence. Kinematic limits only. Needs the
`clarabel` Python package (not in the test virtualenv). Not run by the tests.

usage: python conic_route.py PATH.toml [fixed] [conic] [--trace]"""
import json, sys, time
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
import casadi as ca
import numpy as np
import scipy.sparse as sp
import clarabel
from peer_planner import load, start
from tight_family import maxima

def build(points, limits, h_min, mode):
    m, nj = points.shape
    ns = m + 1; nk = ns + 1
    h = ca.SX.sym("h", ns)
    mk_free = [ca.SX.sym(f"M{j}", nk - 2) for j in range(nj)]
    qv = [ca.SX.sym(f"qv{j}", 2) for j in range(nj)]
    x = ca.vertcat(h, *mk_free, *qv)
    eq, ineq, cones = [], [], []
    knots = []
    for j in range(nj):
        mk = [0] + [mk_free[j][k] for k in range(nk - 2)] + [0]
        q = [points[0, j], qv[j][0]] + [points[k, j] for k in range(1, m - 1)] + [qv[j][1], points[-1, j]]
        knots.append((q, mk))
        for k in range(1, nk - 1):
            hl, hr = h[k - 1], h[k]
            eq.append(hl * mk[k - 1] + 2 * (hl + hr) * mk[k] + hr * mk[k + 1]
                      - 6 * ((q[k + 1] - q[k]) / hr - (q[k] - q[k - 1]) / hl))
        eq.append(q[1] - q[0] - h[0] ** 2 * mk[1] / 6)
        eq.append(q[nk - 2] - q[nk - 1] - h[ns - 1] ** 2 * mk[nk - 2] / 6)
    def state(j, i, s):
        q, mk = knots[j]
        hi = h[i]; t0 = s * hi; t1 = hi - t0
        mi, mj, qi, qj = mk[i], mk[i + 1], q[i], q[i + 1]
        vel = -mi * t1**2 / (2 * hi) + mj * t0**2 / (2 * hi) + (qj / hi - mj * hi / 6) - (qi / hi - mi * hi / 6)
        acc = mi * t1 / hi + mj * t0 / hi
        return vel, acc
    for j in range(nj):
        q, mk = knots[j]
        v = limits["velocity"][j]
        for i in range(ns):
            if i > 0:
                r = state(j, i, 0)[0] / v
                ineq += [r - 1, -r - 1]
            if mode == "conic":
                v0, a0 = state(j, i, 0)
                b0 = v0 / v; b2 = state(j, i, 1)[0] / v; b1 = (v0 + h[i] * a0 / 2) / v
                for sg in (1, -1):
                    cones.append((1 - sg * b0, 1 - sg * b1, 1 - sg * b2))
            else:
                for s in (0.25, 0.5, 0.75):
                    r = state(j, i, s)[0] / v
                    ineq += [r - 1, -r - 1]
        a = limits["acceleration"][j]
        for k in range(1, nk - 1):
            ineq += [mk[k] / a - 1, -mk[k] / a - 1]
        jl = limits["jerk"][j]
        for i in range(ns):
            r = (mk[i + 1] - mk[i]) / h[i] / jl
            ineq += [r - 1, -r - 1]
    return x, ca.sum1(h), ca.vertcat(*eq), ca.vertcat(*ineq), cones, ns

def peak_excess(c):
    # c = (V-b0, V-b1, V-b2) normalised: the quadratic 1 - B(s) >= 0 on [0,1]; returns max(0, -min).
    c0, c1, c2 = c
    lo = min(c0, c2)
    den = c0 - 2 * c1 + c2
    if den > 0:
        s = (c0 - c1) / den
        if 0 < s < 1:
            lo = min(lo, (c0 * c2 - c1 * c1) / den)
    return max(0.0, -lo)

def ipopt_fixed(points, limits, h_min, x0):
    x, f, ge, gi, cones, ns = build(points, limits, h_min, "fixed")
    solver = ca.nlpsol("s", "ipopt", {"x": x, "f": f, "g": ca.vertcat(ge, gi)},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-10, "ipopt.sb": "yes"})
    lbx = [h_min] * ns + [-ca.inf] * (x.shape[0] - ns)
    r = solver(x0=x0, lbx=lbx, lbg=[0] * ge.shape[0] + [-ca.inf] * gi.shape[0], ubg=[0] * (ge.shape[0] + gi.shape[0]))
    return np.array(r["x"]).ravel(), int(solver.stats()["iter_count"])

def sqp(arm, points, limits, h_min, mode, trace=False, max_it=300, x_start=None):
    x, f, ge, gi, cones, ns = build(points, limits, h_min, mode)
    n = x.shape[0]; ne = ge.shape[0]; ni = gi.shape[0]; nc = len(cones)
    cvec = ca.vertcat(*[ca.vertcat(*c) for c in cones]) if nc else ca.SX(0, 1)
    le = ca.SX.sym("le", ne); li = ca.SX.sym("li", ni); lc = ca.SX.sym("lc", cvec.shape[0])
    L = f + ca.dot(le, ge) + ca.dot(li, gi) - ca.dot(lc, cvec)
    F = ca.Function("F", [x], [f, ca.gradient(f, x), ge, ca.jacobian(ge, x), gi, ca.jacobian(gi, x), cvec, ca.jacobian(cvec, x)])
    H = ca.Function("H", [x, le, li, lc], [ca.hessian(L, x)[0]])
    xk = np.array(start(arm, points, limits, h_min), dtype=float) if x_start is None else x_start.copy()
    lam_e = np.zeros(ne); lam_i = np.zeros(ni); lam_c = np.zeros(3 * nc)
    rho = 1.0
    def ev(xv):
        out = F(xv)
        return [np.array(o.full()).ravel() if o.shape[1] == 1 else sp.csc_matrix(o.sparse()) for o in out]
    def viol(ge_, gi_, c_):
        v = np.abs(ge_).sum() + np.maximum(gi_, 0).sum()
        v += sum(peak_excess(c_[3 * k:3 * k + 3]) for k in range(nc))
        return v
    fk, gk, gek, Jek, gik, Jik, ck, Jck = ev(xk)
    t0 = time.perf_counter()
    status = "max_iterations"
    for it in range(max_it):
        Hk = np.array(H(xk, lam_e, lam_i, lam_c).full())
        w, V = np.linalg.eigh(Hk)
        scale = max(1.0, np.abs(w).max())
        w = np.maximum(np.abs(w), 1e-8 * scale)
        P = (V * w) @ V.T
        if it == 0:
            P[np.arange(ns), np.arange(ns)] += 1.0 / xk[:ns]
        # variables z = (d, wcone[nc])
        nz = n + nc
        Pz = sp.block_diag([sp.csc_matrix(P), sp.csc_matrix((nc, nc))]).tocsc()
        Pz = sp.triu(Pz).tocsc()
        q = np.r_[gk, np.zeros(nc)]
        A_rows = []; b_rows = []; cone_list = []
        Z = lambda r: sp.csc_matrix((r, nc))
        # equalities: ge + Je d = 0 -> s = -ge - Je d in zero cone: A = Je, b = -ge
        A_rows.append(sp.hstack([Jek, Z(ne)])); b_rows.append(-gek); cone_list.append(clarabel.ZeroConeT(ne))
        # inequalities gi + Ji d <= 0
        A_rows.append(sp.hstack([Jik, Z(ni)])); b_rows.append(-gik)
        # step bounds on h: |d_h| <= 0.5 h, and h + d >= h_min
        Eh = sp.hstack([sp.eye(ns), sp.csc_matrix((ns, n - ns)), Z(ns)])
        A_rows += [Eh, -Eh]; b_rows += [0.5 * xk[:ns], np.minimum(0.5 * xk[:ns], xk[:ns] - h_min)]
        nn = ni + 2 * ns
        if nc:
            # c1 + J1 d + w >= 0 -> s = c1 + J1 d + w: A = [-J1, -I], b = c1
            J = Jck
            A_rows.append(sp.hstack([-J[1::3], -sp.eye(nc)])); b_rows.append(ck[1::3]); nn += nc
        cone_list.append(clarabel.NonnegativeConeT(nn))
        for k in range(nc):
            J0 = Jck[3 * k]; J2 = Jck[3 * k + 2]
            ek = sp.csc_matrix(([-2.0], ([0], [k])), shape=(1, nc))
            A_rows.append(sp.vstack([sp.hstack([-(J0 + J2), Z(1)]), sp.hstack([-(J0 - J2), Z(1)]), sp.hstack([sp.csc_matrix((1, n)), ek])]))
            b_rows.append(np.array([ck[3 * k] + ck[3 * k + 2], ck[3 * k] - ck[3 * k + 2], 0.0]))
            cone_list.append(clarabel.SecondOrderConeT(3))
        A = sp.vstack(A_rows).tocsc(); b = np.concatenate(b_rows)
        st = clarabel.DefaultSettings(); st.verbose = False
        st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-12
        sol = clarabel.DefaultSolver(Pz, q, A, b, cone_list, st).solve()
        z = np.array(sol.z); d = np.array(sol.x)[:n]
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            status = f"qp {sol.status}"; break
        # multipliers: in Clarabel, Lagrangian x'Px/2 + q'x + z'(Ax - b): eq/ineq duals in g<=0 form
        lam_e = z[:ne]; lam_i = z[ne:ne + ni]
        if nc:
            y = z[ne + ni + 2 * ns: ne + ni + 2 * ns + nc]
            zc = z[ne + ni + 2 * ns + nc:].reshape(nc, 3)
            lc = np.zeros(3 * nc)
            lc[0::3] = zc[:, 0] + zc[:, 1]; lc[1::3] = y; lc[2::3] = zc[:, 0] - zc[:, 1]
            lam_c = lc
        v0 = viol(gek, gik, ck)
        # stationarity of the NLP at xk with the new multipliers
        grad_L = gk + Jek.T @ lam_e + Jik.T @ lam_i - (Jck.T @ lam_c if nc else 0)
        stat = np.abs(grad_L[ns:]).max() if n > ns else 0.0
        dn = np.abs(d).max()
        if trace:
            print(f"it {it} f {float(np.asarray(fk).ravel()[0]):.12f} viol {v0:.2e} |d| {dn:.2e} stat(M) {stat:.2e}", flush=True)
        if dn < 1e-11 and v0 < 1e-10:
            status = "converged"; break
        rho = max(rho, 1.5 * np.abs(z[:ne + ni]).max(), 1.5 * (np.abs(lam_c).max() if nc else 0))
        phi0 = fk + rho * v0
        D = gk @ d - rho * v0
        alpha = 1.0
        while alpha > 1e-12:
            xt = xk + alpha * d
            out = ev(xt)
            phit = out[0] + rho * viol(out[2], out[4], out[6])
            if np.isfinite(phit) and phit <= phi0 + 1e-4 * alpha * min(D, 0) + 1e-13 * (1 + abs(phi0)):
                break
            alpha /= 2
        else:
            status = "line search"; break
        xk = xt; fk, gk, gek, Jek, gik, Jik, ck, Jck = out
    wall = time.perf_counter() - t0
    hsol = xk[:ns]
    vmax = maxima(arm, points, hsol)["velocity"] / np.asarray(limits["velocity"])
    return {"mode": mode, "status": status, "iterations": it, "time_s": round(wall, 2), "T": float(np.asarray(fk).ravel()[0]),
            "max_velocity_over_limit": float(vmax.max()), "cones": nc}

def main():
    path = sys.argv[1]
    arm, points, _, h_min = load(path)
    m = points.shape[0]
    h = np.full(m + 1, 0.5); h[0] = h[-1] = 1.0
    slow = maxima(arm, points, h)
    limits = {k: 0.6 * slow[k] for k in ("velocity", "acceleration", "jerk")}
    x0 = np.array(start(arm, points, limits, h_min), dtype=float)
    t = time.perf_counter()
    xf, its = ipopt_fixed(points, limits, h_min, x0)
    print(json.dumps({"ipopt_fixed_iterations": its, "time_s": round(time.perf_counter() - t, 2), "T": float(xf[:m + 1].sum())}))
    for mode in [a for a in sys.argv[2:] if not a.startswith("--")] or ["fixed", "conic"]:
        print(json.dumps({"points": m, **sqp(arm, points, limits, h_min, mode, trace="--trace" in sys.argv, x_start=xf)}), flush=True)

main()
