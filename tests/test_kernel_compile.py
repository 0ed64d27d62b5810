"""What makes the first run's compile slow, kept out of skfsi's numba kernels (issue 23, 3).

An array assigned to a slice (``A[:, 0:3] = B``) makes numba compile its shape-mismatch
message, a formatted string (``str`` of the shapes, ``join``, ``repr``: numba's unicode
overloads): 2.4-3.4 s CPU of the main job's cold compile, once per process, measured
by ``validation/bench_compile.py`` (``bench_compile_kernels.csv``: the
``ol_raise_with_shape_context_cpu`` rows). A scalar fill (``A[:] = 0.0``) does not; an
element-wise loop does not. The scan is of the source (it needs no compile) and sees the
slice form only: a row assigned by an integer index (``A[i] = b`` with ``b`` an array, as
``assemble`` had until f71b032) needs the types to tell from a scalar store.
"""

from __future__ import annotations

import ast
from pathlib import Path

import skfsi

PACKAGE = Path(skfsi.__file__).parent

#: Slice assignments from arrays still in kernels, each with its reason (none today: the
#: six of harmonic_element.py became loops, the main job's first run 105 -> 61 signatures).
KNOWN: set[tuple[str, str, str]] = set()


def _is_scalar(value: ast.expr) -> bool:
    """A literal number (or its negative) or numpy's inf / nan: a fill, no shape check."""
    if isinstance(value, ast.UnaryOp):
        value = value.operand
    if isinstance(value, ast.Constant):
        return isinstance(value.value, (int, float, bool))
    return ast.unparse(value) in ("np.inf", "np.nan", "math.inf", "math.nan")


def slice_assignments(source: str) -> list[tuple[str, str]]:
    """``(kernel, statement)`` of each non-scalar assignment to a slice in an njit kernel."""
    found = []
    for fn in ast.walk(ast.parse(source)):
        if not isinstance(fn, ast.FunctionDef):
            continue
        if not any("njit" in ast.unparse(d) for d in fn.decorator_list):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.Assign):
                targets = node.targets
            elif isinstance(node, ast.AugAssign):
                targets = [node.target]
            else:
                continue
            for t in targets:
                if not isinstance(t, ast.Subscript):
                    continue
                index = t.slice.elts if isinstance(t.slice, ast.Tuple) else [t.slice]
                if any(isinstance(i, ast.Slice) for i in index) and not _is_scalar(node.value):
                    found.append((fn.name, ast.unparse(node)))
    return found


def test_scan_finds_array_to_slice_assignments():
    src = '''
@njit(cache=True)
def k(A, B, x):
    A[:, 0:3] = B
    A[1:] += B
    A[:] = 0.0
    A[:, :] = -1
    x[:] = np.inf
    A[0, 1] = B[0, 0]

def not_a_kernel(A, B):
    A[:] = B
'''
    assert slice_assignments(src) == [("k", "A[:, 0:3] = B"), ("k", "A[1:] += B")]


def test_no_new_array_to_slice_assignment_in_the_kernels():
    found = set()
    for path in sorted(PACKAGE.rglob("*.py")):
        source = path.read_text()
        if "njit" not in source:
            continue
        rel = path.relative_to(PACKAGE).as_posix()
        found |= {(rel, name, stmt) for name, stmt in slice_assignments(source)}
    assert found - KNOWN == set()


def test_numba_messages_plain_while_skfsi_compiles_and_restored_after():
    """While one of skfsi's kernels compiles, numba's highlighting is the identity (it
    wrapped each of the ~6000 messages of rejected overloads in colorama's terminal state,
    ~5 % of a cold compile); a typing error keeps its text; after it, numba's own methods
    are back."""
    import unittest.mock

    import numba
    import pytest
    from numba.core import errors

    from skfsi import _numba

    _numba.load()  # the listener (a kernel's first call registers it)
    scheme = errors.termcolor()
    seen = []

    def kernel(x):
        return x.no_such_attribute

    kernel.__module__ = "skfsi.shell.fake"  # the listener tells skfsi's kernels by module
    real = _numba._plain_messages

    def spy(on):
        real(on)
        seen.append((on, scheme.errmsg("m"), scheme.filename("f")))

    with unittest.mock.patch.object(_numba, "_plain_messages", spy):
        with pytest.raises(errors.TypingError, match="no_such_attribute"):
            numba.njit(kernel)(1.0)
    assert seen[0] == (True, "m", "f")  # plain: no escape codes around the text
    assert seen[-1][0] is False
    assert not set(vars(scheme)) & set(_numba._MARKUP)  # numba's own methods again
