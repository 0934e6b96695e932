"""sandbox.model.kdtree: scipy's cKDTree without importing the rest of scipy.spatial, the very class a later
``import scipy.spatial`` gives, and the usual import where loading the module by itself fails (each case in a
fresh interpreter: the test process has long imported scipy.spatial)."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def _python(code: str) -> str:
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_the_tree_comes_without_the_rest_of_scipy_spatial():
    out = _python("""
        import sys
        import numpy as np
        from sandbox.model.kdtree import cKDTree
        alone = [m for m in ("scipy.spatial", "scipy.special", "scipy.spatial.distance") if m in sys.modules]
        pts = np.random.default_rng(3).uniform(0, 50, (400, 2))
        pairs = cKDTree(pts).query_pairs(4.0, output_type="ndarray")
        import scipy.spatial
        same = scipy.spatial.cKDTree is cKDTree
        ref = scipy.spatial.cKDTree(pts).query_pairs(4.0, output_type="ndarray")
        print(alone, same, len(pairs) > 0 and np.array_equal(pairs, ref))
    """)
    assert out == "[] True True"


def test_after_scipy_spatial_it_is_scipy_spatials_class():
    assert _python("""
        import scipy.spatial
        from sandbox.model.kdtree import cKDTree
        print(cKDTree is scipy.spatial.cKDTree)
    """) == "True"


def test_where_the_module_cannot_be_loaded_alone_the_usual_import_runs():
    out = _python("""
        import importlib.machinery, importlib.util, sys
        real = importlib.util.module_from_spec
        def failing(spec):
            if spec.name == "scipy.spatial._ckdtree":
                raise ImportError("not alone")
            return real(spec)
        importlib.util.module_from_spec = failing
        from sandbox.model.kdtree import cKDTree
        import scipy.spatial
        print("scipy.spatial" in sys.modules, cKDTree is scipy.spatial.cKDTree)
    """)
    assert out == "True True"
    out = _python("""
        import importlib.util, sys
        real = importlib.util.find_spec
        importlib.util.find_spec = lambda name, package=None: None if name == "scipy.spatial" else real(name, package)
        from sandbox.model.kdtree import cKDTree  # (no package found: the usual import)
        importlib.util.find_spec = real
        import scipy.spatial
        print("scipy.spatial" in sys.modules, cKDTree is scipy.spatial.cKDTree)
    """)
    assert out == "True True"
