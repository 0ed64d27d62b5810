"""How large is the flow's own response to a non-axisymmetric shape? (issue 21, item 2)

The level-3 harmonic check (``skfsi snap --level 3 --modes 8``) with the flow's response
to each mode's shape in the tangents (``--flow-response``,
:mod:`skfsi.coupling.flow_stiffness`) and without it (the default: each coupled state's
traction held as a follower load, the check before issue 21), for the Fig. 1c shell
(axisymmetric holds), the
designer's default shell (``design.csv``'s 50 mL/min design: R 16.56 mm, h 0.2199 mm,
35 deg, Rc 12.5 mm, E 1.1 MPa; the open tube, as its level 3) and a Fig. 4 shell that
ovalises (R 15 mm, h 0.3 mm, 60 deg, Rc 18.56 mm: delta 0.7, R/h 50). Per shell and
setting: the threshold, the first crossing's wave number and flow rate, each mu_n at the
threshold (E h / R^2) and the check's seconds, with the machine's load. Writes
``harmonic_flow.csv``.

    python harmonic_flow.py [--quick] [--out DIR]

``--quick``: the Fig. 1c shell alone, wave numbers up to 4, the command run in this
process (``skfsi.cli.main``, the same JSON) rather than from the shell.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys

from _common import machine, parser, write_csv

SHELLS = {
    "fig1c": [],
    "designer_default": [
        "--R-mm", "16.562744558400436", "--h-mm", "0.21985287710654566",
        "--theta-deg", "35", "--Rc-mm", "12.5", "--E-MPa", "1.1",
    ],
    "fig4_60deg_delta0.7_Rh50": [
        "--R-mm", "15", "--h-mm", "0.3", "--theta-deg", "60", "--Rc-mm", "18.55769",
    ],
}  # fmt: skip


def run(args: list[str], modes: int, flow: bool, here: bool = False) -> dict:
    """``skfsi snap --level 3 --modes M --json`` on the shell ``args``: its level 3 (``here``:
    in this process; otherwise from the shell)."""
    cmd = ["snap", "--level", "3", "--modes", str(modes), "--json", *args]
    cmd += ["--flow-response"] if flow else []
    if here:
        from skfsi.cli import main

        with contextlib.redirect_stdout(io.StringIO()) as out:
            code = main(cmd)
        if code != 0:
            raise RuntimeError(f"skfsi {' '.join(cmd)}: exit status {code}")
        return json.loads(out.getvalue())["levels"]["3"]
    skfsi = os.path.join(os.path.dirname(sys.executable), "skfsi")
    out = subprocess.run([skfsi, *cmd], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)["levels"]["3"]


def main() -> None:
    a = parser(__doc__.splitlines()[0]).parse_args()
    shells = {"fig1c": SHELLS["fig1c"]} if a.quick else SHELLS
    modes = 4 if a.quick else 8
    rows = []
    for name, args in shells.items():
        for flow in (False, True):
            load = os.getloadavg()[0]
            lv = run(args, modes, flow, here=a.quick)
            mu = lv["eigenvalues_at_threshold"] or {}
            row = dict(
                shell=name,
                flow_response=lv.get("flow_response", flow),
                Q_cr_ml_min=lv["Q_cr_ml_min"],
                axisymmetric_holds=lv["axisymmetric_holds"],
                asymmetric_n=lv["asymmetric_n"],
                asymmetric_Q_cr_ml_min=lv["asymmetric_Q_cr_ml_min"],
                asymmetric_Q_over_Q_cr=lv["asymmetric_Q_over_Q_cr"],
                **{f"mu_{n}": v for n, v in mu.items()},
                harmonic_seconds=lv["harmonic_seconds"],
                seconds=lv["seconds"],
                load=load,
                machine=machine(),
            )
            print({k: row[k] for k in list(row)[:7]}, f"{row['harmonic_seconds']:.1f} s")
            rows.append(row)
    write_csv(a.out / ("harmonic_flow_quick.csv" if a.quick else "harmonic_flow.csv"), rows)


if __name__ == "__main__":
    main()
