"""The kernel's data layout: generated indices, the bump-slot loop bit-identical to the unrolled
kernel it replaced, and the compiled-cache key that follows the modules the kernel inlines."""

import hashlib
import os
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cosim.contracts.messages import Bump, Friction, Graininess, HapticScene, ReturnForce
from lever import kernel as K
from lever import kernel_layout as L
from lever.device import DeviceParams, SimLever
from lever.human import HANDS

# sha256 of every trace and the final state/noise arrays of `_golden_run`, recorded with the
# unrolled kernel (five copies of the bump code, hand-numbered indices) before the loop rewrite.
GOLDEN_SHA256 = "a300c039a58807c52947ec47ea5f8ca9d4fdb7737ea4d385cd907bfa93a705b1"

FOUR = (
    Bump(center_m=0.05, width_m=0.004, max_N=6.0),
    Bump(center_m=0.07, width_m=0.003, max_N=8.0),
    Bump(center_m=0.09, width_m=0.005, max_N=4.0),
    Bump(center_m=0.11, width_m=0.004, max_N=10.0),
)


def _golden_run() -> str:
    """Every path of the bump slots: four active, a level change in place, slot reuse by new
    geometry, the fade to neutral (max over all levels), the watchdog, a rigid hand."""
    h = hashlib.sha256()
    scenes = [
        HapticScene(bumps=FOUR, friction=Friction(), return_force=ReturnForce(5.0, 0.12)),
        HapticScene(bumps=(FOUR[0], Bump(0.07, 0.003, 3.0), FOUR[3])),
        HapticScene(
            bumps=(Bump(0.06, 0.004, 7.0), FOUR[1], Bump(0.1, 0.002, 9.0)),
            graininess=Graininess(start_m=0.03, end_m=0.12),
        ),
        HapticScene(bumps=FOUR[::-1], graininess=Graininess(start_m=0.03, end_m=0.12)),
        None,
    ]
    # the golden trace was recorded with hand (a) on the grip of that time (3 kN/m, 15 N s/m),
    # before HandParams' default grip moved to the middle of its declared range
    recorded = replace(HANDS["a"], grip_stiffness_N_m=3000.0, grip_damping_N_s_m=15.0)
    for hand in (recorded, HANDS["c"].with_coupling("rigid")):
        lev = SimLever(DeviceParams(), hand=hand, seed=7, position0_m=0.04)
        for i, scene in enumerate(scenes):
            lev.set_scene(scene)
            for c in range(40):
                tr = np.zeros((100, K.TRACE_COLS))
                x = 0.04 + 0.08 * abs(((c + 10 * i) % 40) / 20.0 - 1.0)
                if i < 3 or c < 5:  # the fourth scene stops coming: the watchdog fades it
                    lev.set_scene(scene)
                lev.advance(100, x, tr)
                h.update(tr.tobytes())
        h.update(lev._s.tobytes())
        h.update(lev._rng.tobytes())
    return h.hexdigest()


def test_bump_loop_is_bit_identical_to_the_unrolled_kernel():
    assert _golden_run() == GOLDEN_SHA256


def test_layouts_are_packed_and_named_once():
    """Every index comes from its table: slots contiguous, no overlap, flat names agree."""
    for table, tup, n, prefix in (
        (L.P_LAYOUT, K.P, K.N_P, "P"),
        (L.S_LAYOUT, K.S, K.N_S, "S"),
        (L.TR_LAYOUT, K.TR, K.TRACE_COLS, "TR"),
    ):
        covered = []
        for name, count, meaning in table:
            first = getattr(tup, name)
            assert getattr(K, f"{prefix}_{name}") == first
            assert meaning
            covered += range(first, first + count)
        assert covered == list(range(n))
    assert K.P_BUMP_W - K.P_BUMP_C == K.MAX_BUMPS and K.S_GR - K.S_BUMP == K.MAX_BUMPS


def test_the_generated_index_module_is_the_tables():
    """lever/kernel_index.py (the typed index names mypy and the kernel read) is exactly what
    lever/kernel_layout.py's tables give: an edited table without regenerating fails here."""
    assert L.INDEX_PATH.read_text() == L.render()
    assert L.main(["--check"]) == 0
    assert K.MAX_BUMPS == L.MAX_BUMPS


_CACHE_PROBE = """
from lever import kernel as K
from lever.device import SimLever
SimLever().advance(10, 0.0)
print(len(K.run_ticks.stats.cache_hits), len(K.run_ticks.stats.cache_misses))
"""


@pytest.mark.process
@pytest.mark.slow
def test_cache_follows_the_inlined_modules_without_deleting_files(tmp_path):
    """An edit of patterns.py (which numba's own stamp does not see) compiles afresh; the
    cached files of the previous version stay where they were.

    The copied tree starts with the checkout's cache files: numba's index is keyed on the
    source's stamp (its contents in numba 0.68, mtime and size in older releases: the copy keeps
    both) and the function, not on its path. So its first probe loads them, and numba compiles
    the kernel once here, for the edit (twice in a checkout whose cache is cold). Slow for that
    compile."""
    root = Path(__file__).resolve().parents[2]
    K.load()  # the checkout's cache holds this source's kernel (compiled now if it did not)
    shutil.copytree(
        root / "lever", tmp_path / "lever", ignore=shutil.ignore_patterns("__pycache__")
    )
    cache = tmp_path / "lever" / "__pycache__"  # the copy's: in its tree (no NUMBA_CACHE_DIR)
    cache.mkdir()
    for f in _kernel_cache_files(Path(K.run_ticks._cache.cache_path)):
        shutil.copy2(f, cache / f.name)  # numba replaces these in one rename: never absent
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(root)])}
    env.pop("NUMBA_CACHE_DIR", None)

    def probe() -> tuple[str, set[str]]:
        out = subprocess.run(
            [sys.executable, "-c", _CACHE_PROBE],
            env=env,
            cwd=tmp_path,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
        return " ".join(out), {p.name for p in _kernel_cache_files(cache)}

    first, files1 = probe()
    assert first == "1 0" and files1  # loaded from the copied cache: nothing compiled
    with open(tmp_path / "lever" / "patterns.py", "a") as f:
        f.write("\n# an edit the kernel inlines\n")
    edited, files2 = probe()
    assert edited == "0 1"  # the digest changed the key: compiled afresh
    assert files2 >= files1  # nothing deleted
    again, files3 = probe()
    assert again == "1 0" and files3 == files2  # the edited version, loaded from the cache


def _kernel_cache_files(folder: Path) -> list[Path]:
    """lever/kernel.py's numba index and data files in `folder`, not numba's temporary files
    (`<name>.tmp.<hex>`, renamed into place when written)."""
    return [f for f in folder.glob("kernel.*") if f.suffix in (".nbi", ".nbc") and f.is_file()]


_LOAD_PROBE = """
import numpy as np
from lever import kernel as K
from lever.device import SimLever
assert K.compiled_versions() == 0
K.load()
assert K.compiled_versions() == 1 and K.load() == 0.0
lev = SimLever(position0_m=0.03)
lev.advance(100, 0.05)
lev.advance(10, 0.06, np.zeros((10, K.TRACE_COLS)))
print(K.compiled_versions())
"""


@pytest.mark.process
def test_load_compiles_the_one_version_every_caller_uses():
    """lever.kernel.load() (a benchmark calls it before timing), first thing in a fresh process,
    gives the very version SimLever.advance dispatches to, with and without a trace."""
    out = subprocess.run(
        [sys.executable, "-c", _LOAD_PROBE], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["1"]


_NO_SCIPY_PROBE = """
import sys
import powertrain.kernel as pk
from lever.node import NodeParams, warm_up
pk.load()
warm_up(NodeParams())  # both kernels loaded (or compiled) and run
print("scipy" in sys.modules)
import scipy.linalg  # still importable: only hidden during numba's BLAS check
print(sys.modules["scipy.linalg"] is not None)
"""


@pytest.mark.process
def test_the_kernels_load_without_scipy_and_leave_it_importable():
    """A `cosim lever` or host process imports no SciPy (cosim/contracts/jit.py: numba's BLAS
    check imported it, 0.13-0.21 s of every kernel process's start), and can import it after."""
    out = subprocess.run(
        [sys.executable, "-c", _NO_SCIPY_PROBE], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["False", "True"]
