"""Orchestration: the tick (:mod:`sandbox.run.tick`), its observers, the one assembly and the Python API.

``sandbox.run`` is also callable: ``sandbox.run(scenario, ...)`` is :func:`sandbox.run.api.run` (the
import system binds the name ``run`` of the package ``sandbox`` to this subpackage, so the function
the public API promises lives here as the module's call).
"""

import sys
import types


class _CallableModule(types.ModuleType):
    def __call__(self, *args, **kwargs):
        from sandbox.run.api import run

        return run(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
