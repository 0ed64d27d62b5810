"""The drag to a tolerance: its mesh graded for the corrected drag, and what its command
imports (issue 23)."""

import subprocess
import sys

from skfsi.flow import drag_to_tolerance
from skfsi.flow.accuracy import DEGREE, GRADING

#: Gamma of the delta = 0.6 disk (validation/flow_convergence.py: P3 corrected by its
#: estimate on two meshes, +- 1e-8).
GAMMA_DISK_06 = 5.4030304


def test_the_corrected_drag_gains_the_next_degree_on_its_graded_mesh():
    """The reported drag is the degree-(k+1) drag of the mesh: at the rim's d^(1/2)
    singularity its rate needs a grading exponent above 1 - 1/(2(k+1)) = 7/8 for P4.
    On the delta = 0.6 disk at rtol = 1e-5 one mesh (6140 dofs) leaves 0.084 of the
    correction (1.55e-6 against the uncorrected 2.0e-5); graded 0.85 as before, the same
    first mesh (5310 dofs) leaves 0.158 (8.6e-6 against 6.3e-5), its estimate misses
    rtol and a second mesh is made: both fail here."""
    assert GRADING[DEGREE] > 1.0 - 1.0 / (2 * (DEGREE + 1))
    res = drag_to_tolerance(0.6, rtol=1e-5)
    assert res.solution.tube.spec.grading == GRADING[DEGREE]
    assert len(res.history) == 1
    true = res.gamma / GAMMA_DISK_06 - 1.0
    true_u = res.gamma_uncorrected / GAMMA_DISK_06 - 1.0
    # the reference's error (2e-9 relative) is 1e-4 of the correction
    assert abs(true) <= 0.12 * abs(res.gamma - res.gamma_uncorrected) / GAMMA_DISK_06
    assert true * true_u > 0  # the remainder keeps the sign of the error
    assert abs(true) <= res.gamma_error_estimate <= 3 * abs(true)


def test_the_drag_command_imports_no_coupling(tmp_path):
    """``skfsi drag`` imports the flow only: not the coupling, the shell, scipy.integrate
    or scipy.optimize that ``skfsi.reports`` brings (0.2 s of its 1.5 s new process, CPU,
    at load 8), nor numba (its import and first call ~0.4 s CPU of ~1.4 s: the drag calls
    no kernel), matplotlib, meshio, Dask or the flow of wave number m. Fails on the code
    before issue 23's round 2 (numba imported by skfsi.geometry and skfsi.mesh.kernels,
    the mesher's flips and the arclength called as numba kernels), and before that on
    the report in ``skfsi.reports``."""
    code = (
        "import sys, io, contextlib\n"
        "from skfsi.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(['drag', '--delta', '0.6', '--rtol', '1e-2', '--json'])\n"
        "heavy = ('skfsi.coupling', 'skfsi.shell', 'skfsi.reports', 'scipy.integrate',\n"
        "         'scipy.optimize', 'matplotlib', 'numba', 'meshio', 'dask')\n"
        "print(sorted(m for m in heavy if m in sys.modules))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, check=True
    )
    assert done.stdout.strip().splitlines()[-1] == "[]"
