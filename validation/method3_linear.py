#!/usr/bin/env python3
"""Linear stability of the coop4 carriers' laws (issue 11, dissertation §4.1.2, §4.1.3.3).

One cable's share of the four-carrier team in the common lateral translation of the plate,
in a vertical plane, linearised about the hanging equilibrium:
  - the payload's share m_P/4 at the bottom (or, with --yaw, the plate's yaw inertia seen at a
    corner, J_zz / (4 r^2), with the yaw gains mapped to the corner: the tension is still the
    weight share m_P g / 4);
  - n massless links with their masses lumped at their centres (the world's chain model,
    models/src/dynamics/cable.rs), with the joint damping of the coop4 files;
  - the carrier at the top, its horizontal force realised by tilting its thrust through the
    SE(3) attitude loop (k_R = 900, k_Omega = 42 per unit inertia) and 5 ms motors;
  - the carrier's law of agent/src/control/payload.rs, linearised: the payload wrench law,
    the desired link direction q_d along mu, the virtual-link filter (20 rad/s), the payload
    acceleration filter (20 rad/s), eq. 4.2 (K_q, K_w) and eq. 4.4.

Method 1's catenary end enters through its Jacobian: at this tension its far end moves 0.735
of a straight link's per newton of horizontal tension (∫ds/V over the 2 m cable, V from
2.45 N at the plate to 4.41 N at the carrier).

Method 3 is run two ways: as eq. 4.4 is printed (the whole desired tension T_d applied by a
carrier that holds no place) and as Ref. [13] applies it (T_d projected on the sensed link,
(q . T_d) q, the cable-attitude loop turning the link). Prints the rightmost eigenvalues (Table 4.3's K_q, K_w,
and the shipped Method 3 gains), the largest stable K_vP, and a (K_q, K_w) scan of the largest
real part for both forms of Method 3 at the shipped payload gains K_xP 4, K_vP 3. Approximate:
planar, one corner's share, no plate roll/pitch; it predicts the coop4 runs' outcomes (Method 1
flies, Method 2 rings, Method 3 as printed is lost; the shipped Method 3 flies; with K_vP = 3
it is lost), not their numbers.

    python validation/method3_linear.py            # translation
    python validation/method3_linear.py --yaw      # the plate's yaw, seen at a corner
"""

import argparse

import numpy as np

G = 9.80665
M_Q, M_LINK, N_LINKS, L = 1.2, 0.04, 5, 2.0  # Table 4.1
LL = L / N_LINKS
MU0 = 0.25 * G  # the weight share of the 1 kg plate: the tension at each corner
CATENARY_JACOBIAN = 0.735


def chain(m_end):
    """Mass matrix, stiffness (gravity + the carrier's hover thrust) and the carrier's row
    for coordinates q = (x_0, z_0, theta_1..theta_n)."""
    nq = 2 + N_LINKS

    def points(q):
        x, z = q[0], q[1]
        pts = [(x, z, m_end)]
        for th in q[2:]:
            s, c = np.sin(th), np.cos(th)
            pts.append((x + 0.5 * LL * s, z - 0.5 * LL * c, M_LINK))
            x, z = x + LL * s, z - LL * c
        pts.append((x, z, M_Q))
        return pts

    def jac(i, q):
        j = np.zeros((2, nq))
        for k in range(nq):
            d = np.zeros(nq)
            d[k] = 1e-6
            a, b = points(q + d)[i], points(q - d)[i]
            j[:, k] = [(a[0] - b[0]) / 2e-6, (a[1] - b[1]) / 2e-6]
        return j

    q0 = np.zeros(nq)
    pts = points(q0)
    extra = MU0 - m_end * G  # the rest of the corner's tension (yaw: the other corners)
    w = sum(p[2] for p in pts) * G + extra

    def potential(q):
        p = points(q)
        return sum(-m * G * z for (_, z, m) in p) - extra * p[0][1] + w * p[-1][1]

    mm = sum(p[2] * jac(i, q0).T @ jac(i, q0) for i, p in enumerate(pts))
    k = np.zeros((nq, nq))
    e = 1e-4
    for a in range(nq):
        for b in range(nq):
            da, db = np.eye(nq)[a] * e, np.eye(nq)[b] * e
            k[a, b] = (
                potential(da + db) - potential(da - db) - potential(db - da) + potential(-da - db)
            ) / (4 * e * e)
    return mm, k, jac(len(pts) - 1, q0)[0], w


def closed_loop(method, m_end=0.25, kx=4.0, kv=3.0, kq=0.1, kw=0.05, rate=True, cjd=0.002):
    """A of the closed loop. method: 1, 2, '3-printed' or '3-projected'. kx, kv: the payload
    gains of the whole team (each carrier's share is a quarter)."""
    mm, kk, jc, w = chain(m_end)
    mi = np.linalg.inv(mm)
    nq = len(jc)
    ns = 2 * nq + 7
    jscale = CATENARY_JACOBIAN if method == 1 else 1.0
    m_tot = M_Q + N_LINKS * M_LINK

    def f(s):
        q, dq = s[:nq], s[nq:2 * nq]
        yq, dyq, ya, dya, phi, dphi, mom = s[2 * nq:]
        x0, v0 = q[0], dq[0]
        x5, v5 = jc @ q, jc @ dq
        mu_h = (-kx * x0 - kv * v0) / 4
        dmu_h = (-kx * v0 - kv * dya) / 4
        thd = jscale * mu_h / MU0
        dthd = jscale * dmu_h / MU0 if rate else 0.0
        f_perp = m_tot * L * (kq * (thd - yq) - kw * (dyq - dthd))
        if method == "3-projected":
            # (q . T_d) q, T_d = mu - m_L g e3: along the sensed link, the carrier-end tension.
            t_par = (MU0 + N_LINKS * M_LINK * G) * yq
        else:
            t_par = mu_h
        force = t_par + f_perp
        if method in (1, 2):
            force += -5.0 * (x5 - (x0 + L * thd)) - 4.0 * (v5 - (v0 + L * dthd))
        phic = force / w
        gen = -kk @ q + jc * (w * phi)
        for j in range(N_LINKS - 1):
            tq = cjd * (dq[2 + j + 1] - dq[2 + j])
            gen[2 + j] += tq
            gen[2 + j + 1] -= tq
        ds = np.zeros(ns)
        ds[:nq] = dq
        ds[nq:2 * nq] = mi @ gen
        th_m = (x5 - x0) / L
        ds[2 * nq:2 * nq + 2] = [dyq, 400.0 * (th_m - yq) - 40.0 * dyq]
        ds[2 * nq + 2:2 * nq + 4] = [dya, 400.0 * (v0 - ya) - 40.0 * dya]
        momc = 900.0 * (phic - phi) - 42.0 * dphi
        ds[2 * nq + 4:] = [dphi, mom, (momc - mom) / 0.005]
        return ds

    a = np.zeros((ns, ns))
    for j in range(ns):
        d = np.eye(ns)[j] * 1e-6
        a[:, j] = (f(d) - f(-d)) / 2e-6
    return a


def rightmost(a, k=4):
    ev = np.linalg.eigvals(a)
    ev = ev[(ev.imag >= -1e-9) & (np.abs(ev) > 1e-6)]
    return ev[np.argsort(-ev.real)][:k]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--yaw", action="store_true", help="the plate's yaw mode at a corner")
    a = ap.parse_args()
    if a.yaw:
        # J_zz = 0.1667 at r = 0.707 m: 0.0835 kg per corner; k_R 3, k_w 1.5 on the plate are
        # 6 and 3 in the team's force units; the tension rate carries no moment rate.
        case = dict(m_end=0.1667 / 2, kx=6.0, kv=3.0, rate=False)
    else:
        case = dict(m_end=0.25, kx=4.0, kv=3.0)
    print("rightmost eigenvalues, Table 4.3's K_q 0.1, K_w 0.05:")
    for m in (1, 2, "3-printed", "3-projected"):
        ev = rightmost(closed_loop(m, **case))
        print(f"  Method {m!s:12}", "  ".join(f"{z.real:+.3f}{z.imag:+.2f}j" for z in ev))
    # coop4-method3.toml: Table 4.3's carrier gains moved onto the link (K_q = K_xQ / M_Q,
    # K_w = K_vQ / M_Q), and the largest payload velocity gain they keep stable.
    kq, kw = 5.0 / 1.4, 4.0 / 1.4
    shipped = dict(case, kv=0.5) if not a.yaw else case
    ev = rightmost(closed_loop("3-printed", kq=kq, kw=kw, **shipped))
    print(f"  Method 3 shipped ", "  ".join(f"{z.real:+.3f}{z.imag:+.2f}j" for z in ev))
    if not a.yaw:
        for gains in ((0.1, 0.05), (kq, kw)):
            lo, hi = 0.0, 5.0
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                c = dict(case, kv=mid)
                ok = rightmost(closed_loop("3-printed", kq=gains[0], kw=gains[1], **c), 1)[0].real < 0
                lo, hi = (mid, hi) if ok else (lo, mid)
            print(f"  Method 3, K_q {gains[0]:.3g}, K_w {gains[1]:.3g}: stable for K_vP < {lo:.3f}")
    kws = [0, 0.05, 0.3, 1, 3, 10]
    for m in ("3-printed", "3-projected"):
        print(f"\nMethod {m}: largest real part (1/s) over K_q (rows) x K_w {kws}")
        for kq in [0, 0.1, 1, 3, 10, 30]:
            row = [rightmost(closed_loop(m, kq=kq, kw=kw, **case), 1)[0].real for kw in kws]
            print(f"  K_q {kq:5g} ", " ".join(f"{r:+.2f}" for r in row))


if __name__ == "__main__":
    main()
