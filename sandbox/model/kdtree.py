"""scipy's k-d tree (``cKDTree``), the batched index over all cars, without the rest of ``scipy.spatial``.

``from scipy.spatial import cKDTree`` runs the package's ``__init__``, which also imports its distance
functions (and through them ``scipy.special``), the convex hulls, the rotations and the spherical
interpolation: about 0.09 s of every ``laneless`` start on this machine, for modules no run uses
(benchmarks/startup.py; docs/performance.md, issue 26's start-up). :func:`_load` takes the compiled module
``scipy.spatial._ckdtree`` by itself instead, under its own name in ``sys.modules``, so a later ``import
scipy.spatial`` (by the user, or by anything else) finds that very module and its very class: one ``cKDTree``
either way, the same code and so the same results (pickles included). One difference is left: a package imported
after the module has no ``_ckdtree`` attribute (Python binds a submodule to its package only when it loads it),
which only code reaching into scipy's private module through the package would see. Where scipy's layout is
other than that (no such module file, or loading it fails), the usual import runs.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys

__all__ = ["cKDTree"]

_NAME = "scipy.spatial._ckdtree"


def _load():
    """The ``cKDTree`` class: from the module already imported, from its file alone, or by the usual import."""
    done = sys.modules.get(_NAME)
    if done is None and "scipy.spatial" not in sys.modules:
        try:
            done = _alone()
        except Exception:  # (another scipy: the usual import below)
            sys.modules.pop(_NAME, None)
            done = None
    if done is None:
        from scipy.spatial import cKDTree

        return cKDTree
    return done.cKDTree


def _alone():
    """``scipy.spatial._ckdtree`` loaded from its file, its package left unimported (None: no such file)."""
    package = importlib.util.find_spec("scipy.spatial")  # (imports scipy itself, which is light; not the package)
    if package is None or not package.submodule_search_locations:
        return None
    spec = importlib.machinery.PathFinder.find_spec(_NAME, list(package.submodule_search_locations))
    if spec is None or not isinstance(spec.loader, importlib.machinery.ExtensionFileLoader):
        return None
    module = importlib.util.module_from_spec(spec)
    sys.modules[_NAME] = module
    spec.loader.exec_module(module)
    return module


cKDTree = _load()
