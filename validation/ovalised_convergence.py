"""The ovalised shell's own snap: convergence, the pole, the energy, the cost (issue 21).

Where a wave number n crosses before the axisymmetric fold, skfsi.shell.ovalised follows
the bifurcated branch (wave numbers 0, n, ..., (K - 1) n, cos family; uniform follower
pressure, level 1) from Koiter's state to its first instability: the branch's limit point,
or a secondary bifurcation in a symmetry class the truncation leaves out (the odd
harmonics of an n = 2 branch among them), whichever comes first. This script measures, on
the paper's theta = 60 deg, R/h = 50, nu = 0.5 cap held at a point:

* convergence of both loads in K (harmonics), in the varphi quadrature (nq points per
  period 2 pi / n) and in the meridian elements;
* the pole: a point-held pole (every harmonic held and clamped at the pole point) against
  a rod of radius s_c (the shell bonded to it), s_c = 1 and 2 deg;
* the small-amplitude branch against Koiter's b (the start extrapolated to xi = 0);
* the energy balance along the branch: the elastic energy's change against the work of
  the follower pressure, integral of lam c_p G . dq (trapezoidal over the states);
* the cost: the branch with its watch of the other classes, against the axisymmetric
  path and its harmonic scan (wall and CPU time; the machine's load from os.getloadavg).

Writes ``ovalised_convergence.csv``. ``--quick``: K = 4 only, no refinement, and it fails
unless the K = 4 limit load is the documented 0.7182 of the fold (to 1e-3), the energy
balance within 1e-3 and the branch's b within 1e-3 of Koiter's.
"""

from __future__ import annotations

import math
import os
import time
import warnings

from _common import machine, parser, write_csv

from skfsi.shell import CapModel, snap
from skfsi.shell import harmonic as hm
from skfsi.shell import ovalised as ov

THETA, HR, NU = math.radians(60.0), 0.02, 0.5


def crossing(elements: int, s_c: float = 0.0):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = CapModel(theta=THETA, h_over_R=HR, nu=NU, s_c=s_c, elements=elements)
    t0 = time.perf_counter()
    c0 = time.process_time()
    res = snap(m)
    t1 = time.perf_counter()
    c1 = time.process_time()
    chk = hm.shell_harmonics(res, 8)
    t2 = time.perf_counter()
    c2 = time.process_time()
    return m, res, chk, (t1 - t0, c1 - c0), (t2 - t1, c2 - c1)


def energy_balance(br: ov.Branch) -> float:
    """|dE - W| / |dE| along the branch's states (W: the load's work, trapezoidal)."""
    prob = br.problem
    E = [prob.energy(s.q) for s in br.states]
    work = 0.0
    prev = None
    for s in br.states:
        _, g, _ = prob.evaluate(s.q, s.lam, tangent=False)
        f = s.lam * g
        if prev is not None:
            work += 0.5 * float((f + prev[0]) @ (s.q - prev[1]))
        prev = (f, s.q)
    dE = E[-1] - E[0]
    return abs(dE - work) / abs(dE)


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    rows = []
    ks = (4,) if args.quick else (4, 6, 8, 10)
    base = 38
    cases = [(k, None, base, 0.0) for k in ks]
    if not args.quick:
        cases += [(6, 2 * ov.default_nq(2, 6), base, 0.0), (6, 16, base, 0.0)]
        cases += [(6, None, 57, 0.0)]
        cases += [(6, None, base, math.radians(1.0)), (6, None, base, math.radians(2.0))]
    cache = {}
    for K, nq, elements, s_c in cases:
        key = (elements, s_c)
        if key not in cache:
            cache[key] = crossing(elements, s_c)
        m, res, chk, t_path, t_scan = cache[key]
        first = chk.first
        if first is None:
            rows.append({"K": K, "elements": elements, "s_c_deg": math.degrees(s_c),
                         "n": 0, "note": "no crossing before the fold"})  # fmt: skip
            continue
        k = hm.koiter(first.crossing, first.n)
        row = {
            "K": K,
            "nq": nq or ov.default_nq(first.n, K),
            "elements": elements,
            "s_c_deg": math.degrees(s_c),
            "n": first.n,
            "lam_fold": res.lam_s,
            "bifurcation_over_fold": first.crossing.lam / res.lam_s,
            "koiter_b": k.b,
        }
        # the limit point of the branch (no watch), then the first instability (watch)
        for watch in (False, True):
            t0, c0 = time.perf_counter(), time.process_time()
            br = ov.ovalised_branch(first.crossing, first.n, K, nq=nq, koiter_result=k,
                                    watch=watch, lam_stop=2 * res.lam_s)  # fmt: skip
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            tag = "watched" if watch else "branch"
            row[f"{tag}_end"] = br.end
            row[f"{tag}_over_fold"] = None if br.lam_snap is None else br.lam_snap / res.lam_s
            row[f"{tag}_xi"] = br.xi_snap
            row[f"{tag}_class"] = br.secondary
            row[f"{tag}_states"] = len(br.states)
            row[f"{tag}_evaluations"] = br.evaluations
            row[f"{tag}_wall_s"] = wall
            row[f"{tag}_cpu_s"] = cpu
            if not watch:
                row["energy_balance"] = energy_balance(br)
        row["axisymmetric_path_wall_s"], row["axisymmetric_path_cpu_s"] = t_path
        row["scan_wall_s"], row["scan_cpu_s"] = t_scan
        row["cost_over_axisymmetric_cpu"] = (row["watched_cpu_s"] + t_scan[1]) / t_path[1]
        row["load"] = os.getloadavg()[0]
        row["machine"] = machine()
        print({key: (f"{v:.5g}" if isinstance(v, float) else v) for key, v in row.items()})
        rows.append(row)
    # the small-amplitude branch against Koiter's b
    m, res, chk, _, _ = cache[(base, 0.0)]
    p, n = chk.first.crossing, chk.first.n
    k = hm.koiter(p, n)
    prob = ov.FourierShell(m, n, 3)
    wM = hm._band_matvec(hm.mode_matrices(p.forms(), n)[1], k.mode)
    slopes = []
    for xi0 in (0.1, 0.2):
        st, _ = ov.branch_start(prob, p, k, xi0)
        xi = float(prob.fields(st.q)[1] @ wM) / float(k.mode @ wM)
        slopes.append((st.lam / k.lam_c - 1) / xi**2)
    b0 = slopes[0] - (slopes[1] - slopes[0]) / 3
    rows.append({"K": 3, "elements": base, "n": n, "koiter_b": k.b, "branch_b": b0,
                 "note": "b from the branch at xi = 0.1, 0.2, extrapolated to 0"})  # fmt: skip
    print(f"Koiter b = {k.b:.6g}, from the branch {b0:.6g} ({b0 / k.b - 1:.2e})")
    write_csv(args.out / "ovalised_convergence.csv", rows)
    if args.quick:
        check(rows[0], b0 / k.b - 1.0)


#: The K = 4 limit load over the fold of docs/guide/harmonic.md (38 elements, nq 12).
LIMIT_K4 = 0.7182


def check(row: dict, b_error: float) -> None:
    """``--quick``'s checks (CI): the K = 4 row against the documented numbers."""
    failed = []
    if abs(row["branch_over_fold"] - LIMIT_K4) > 1e-3 * LIMIT_K4:
        failed.append(f"K = 4 limit load {row['branch_over_fold']:.5g} of the fold, not {LIMIT_K4}")
    if not row["energy_balance"] < 1e-3:
        failed.append(f"energy balance {row['energy_balance']:.3g} (above 1e-3)")
    if not abs(b_error) < 1e-3:
        failed.append(f"the branch's b {b_error:+.3g} off Koiter's (above 1e-3)")
    if failed:
        raise SystemExit("ovalised_convergence --quick: " + "; ".join(failed))


if __name__ == "__main__":
    main()
