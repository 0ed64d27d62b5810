"""numba imported where a kernel is first called, not where it is defined (issue 23).

:func:`skfsi._numba.njit` returns a :class:`~skfsi._numba.Kernel` whose dispatcher (and
``import numba``) is made on its first call. Each case runs in a new interpreter: numba
must not be in ``sys.modules`` before.
"""

import json
import os
import subprocess
import sys
import textwrap


def _run(code: str, tmp_path, **env) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=os.environ | {"NUMBA_CACHE_DIR": str(tmp_path / "cache")} | env,
        check=True,
    )
    return json.loads(done.stdout.splitlines()[-1])


def test_importing_the_cli_the_flow_and_the_mesher_imports_no_numba(tmp_path):
    """``skfsi.cli``, the flow, the mesher and the geometry (whose modules define kernels)
    import neither numba nor matplotlib; the first call of a kernel imports numba and
    gives the kernel's answer (a move across a slit segment crosses it, one beside it
    does not), and the kernel it calls (``_orient``) is numba's dispatcher in its module
    from then on. Fails before issue 23's round 2: ``skfsi._numba`` imported numba."""
    out = _run(
        """
        import json, sys
        import numpy as np
        import skfsi.cli, skfsi.flow, skfsi.mesh, skfsi.geometry, skfsi.drag_report
        from skfsi.mesh import kernels
        before = sorted(m for m in ("numba", "llvmlite", "matplotlib") if m in sys.modules)
        a = np.array([[0.0, -1.0], [2.0, -1.0]])
        b = np.array([[0.0, 1.0], [2.0, -0.5]])
        c, d = np.array([[-1.0, 0.0]]), np.array([[1.0, 0.0]])
        hit = kernels.crossings(a, b, c, d).tolist()
        print(json.dumps(dict(before=before, hit=hit, after="numba" in sys.modules,
                              orient=type(kernels._orient).__name__)))
        """,
        tmp_path,
    )
    assert out["before"] == []
    assert out["hit"] == [True, False]
    assert out["after"] is True
    assert out["orient"] == "CPUDispatcher"


def test_a_kernel_calls_a_kernel_of_another_module_and_pickles_by_name(tmp_path):
    """A kernel that calls another module's kernel compiles (numba resolves the callee
    from the caller's globals, where the callee's dispatcher is put before the caller
    compiles), caches in ``NUMBA_CACHE_DIR`` (not next to the source) and loads from it in
    the next process; a kernel pickles by its module and name, as a function does."""
    (tmp_path / "lazy_a.py").write_text(
        "from skfsi._numba import njit\n\n\n@njit(cache=True)\ndef one_more(x):\n"
        "    return x + 1.0\n"
    )
    (tmp_path / "lazy_b.py").write_text(
        "from lazy_a import one_more\nfrom skfsi._numba import njit\n\n\n"
        "@njit(cache=True)\ndef twice_one_more(x):\n    return 2.0 * one_more(x)\n"
    )
    code = """
        import json, pickle, sys
        import lazy_b
        kernel = lazy_b.twice_one_more
        numba_before = "numba" in sys.modules
        value = kernel(1.5)
        again = pickle.loads(pickle.dumps(kernel))(1.5)
        print(json.dumps(dict(before=numba_before, value=value, again=again,
                              stats=kernel.stats.cache_hits.__len__())))
        """
    env = {"PYTHONPATH": str(tmp_path)}
    first = _run(code, tmp_path, **env)
    assert first == dict(before=False, value=5.0, again=5.0, stats=0)
    assert list((tmp_path / "cache").rglob("*.nbi"))
    assert not (tmp_path / "__pycache__").exists() or not list(
        (tmp_path / "__pycache__").glob("*.nbi")
    )
    second = _run(code, tmp_path, **env)
    assert second["value"] == 5.0 and second["stats"] == 1  # loaded, not compiled
