"""numba's `njit` for the project's kernels, without the SciPy import numba makes for BLAS.

The first time a process compiles a kernel or loads one from numba's cache, numba loads its
array registries. `numba.np.arraymath` then imports `scipy.linalg.cython_blas` to learn whether
`np.dot` may call BLAS. In a `cosim lever` or a host, that import was the only use of SciPy. It
cost 0.13-0.21 s of the 0.55 s spent loading the cached lever kernel (profile, 2026-12-25). With
the import blocked, the process started 0.15-0.3 s sooner (import and warm-up, 3 runs each).

No kernel here calls BLAS: no `np.dot`, `@` or `np.linalg` in lever/kernel.py, patterns.py,
control.py, powertrain/kernel.py or kernel_parts.py. So this module imports that registry with
SciPy hidden, and numba takes BLAS to be missing for the life of the process. A kernel that
needs `np.dot` on arrays would fail to compile with a typing error, and would need the plain
`from numba import njit`. A process that has already imported SciPy (pytest, `cosim
experiment`'s statistics) is left alone. SciPy itself stays importable afterwards: it is only
hidden during this one import.
"""

from __future__ import annotations

import sys

if "scipy" not in sys.modules and "numba.np.arraymath" not in sys.modules:
    sys.modules["scipy"] = None  # type: ignore[assignment]  # hidden: `import scipy` raises
    try:
        import numba.np.arraymath  # noqa: F401  (its BLAS check finds no SciPy)
    finally:
        del sys.modules["scipy"]

from numba import njit

__all__ = ["njit"]
