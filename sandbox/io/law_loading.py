"""Loading a user's law: ``package.module:function`` by import, or a name from the entry points ``laneless.laws``.

The only place that imports a user's code (the io edge), and only when a run asks for it: a scenario
file is data. Validation checks an import path's form and whether its top-level module can be found
(:func:`module_installed`, which executes nothing); :mod:`sandbox.run.laws` imports it when a run is
built, and only when the user opted in (``--trust-code`` / ``trust_code=True``) or an installed
package declares it (an entry point of :data:`ENTRY_POINT_GROUP`).
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import sys
from collections.abc import Callable

__all__ = ["ENTRY_POINT_GROUP", "IMPORT_PATH", "LawError", "installed_laws", "is_import_path", "load_entry_point",
           "load_import_path", "module_installed"]

#: The entry-point group installed packages register named laws in.
ENTRY_POINT_GROUP = "laneless.laws"
#: ``package.module:function`` (dotted module, one attribute name).
IMPORT_PATH = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*$")


class LawError(ValueError):
    """A law that cannot be loaded: the message says which and why."""


def is_import_path(model: str) -> bool:
    """Whether a law's name is ``package.module:function`` (code to import), not a built-in or an entry point."""
    return ":" in model


def installed_laws() -> dict[str, str]:
    """Entry-point name -> ``module:function`` of every law installed packages register (read from the
    packages' metadata: nothing is imported)."""
    from importlib.metadata import entry_points  # (about 10 ms of imports: only for a law that is not built in)

    return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}


def module_installed(path: str) -> bool:
    """Whether the top-level module of ``package.module:function`` can be found on ``sys.path``.

    Only the top-level name is looked up (``importlib.util.find_spec`` of a dotted name would import
    its parents): finding a module reads the path's folders and executes nothing."""
    top = path.split(":")[0].split(".")[0]
    if top in sys.modules:
        return True
    try:
        return importlib.util.find_spec(top) is not None
    except (ImportError, ValueError):
        return False


def load_import_path(path: str) -> Callable:
    """Import ``package.module:function`` and return the function (:class:`LawError` when it cannot).

    This executes the module: callers import only what the user trusted (:mod:`sandbox.run.laws`)."""
    if not IMPORT_PATH.match(path):
        raise LawError(f"{path!r} is not of the form package.module:function")
    module_name, attr = path.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise LawError(f"cannot import module {module_name!r} ({exc}); it must be installed or on PYTHONPATH") \
            from None
    except Exception as exc:  # noqa: BLE001 - a user's module failing at import: say so, with what it raised
        raise LawError(f"importing module {module_name!r} raised {type(exc).__name__}: {exc}") from None
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise LawError(f"module {module_name!r} has no function {attr!r}")
    return fn


def load_entry_point(name: str) -> Callable | None:
    """The law an installed package registers as ``name`` in :data:`ENTRY_POINT_GROUP`, or None."""
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            try:
                fn = ep.load()
            except Exception as exc:  # noqa: BLE001
                raise LawError(f"the {ENTRY_POINT_GROUP} entry point {name!r} ({ep.value}) failed to load: "
                               f"{type(exc).__name__}: {exc}") from None
            if not callable(fn):
                raise LawError(f"the {ENTRY_POINT_GROUP} entry point {name!r} ({ep.value}) is not callable")
            return fn
    return None
