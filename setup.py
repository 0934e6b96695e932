"""The compiled modules, sandbox.model._kernels and sandbox.engine._bodies (everything else is in pyproject.toml).

Both are optional: without a C compiler the build goes on without them and the same code runs without them
(sandbox/model/kernels.py: the numpy code, giving the same results; sandbox/engine/world.py: pymunk's batch API,
giving the same forces and states). ``-ffp-contract=off``: no fused multiply-add, so every product and sum is
rounded as numpy rounds it.
"""

import sys

from setuptools import Extension, setup

_FLAGS = [] if sys.platform == "win32" else ["-ffp-contract=off", "-fno-fast-math"]

setup(ext_modules=[Extension("sandbox.model._kernels", ["sandbox/model/_kernels.c"], extra_compile_args=_FLAGS,
                             optional=True),
                   Extension("sandbox.engine._bodies", ["sandbox/engine/_bodies.c"], extra_compile_args=_FLAGS,
                             optional=True)])
