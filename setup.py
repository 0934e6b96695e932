"""The one compiled module, sandbox.model._kernels (everything else is in pyproject.toml).

It is optional: without a C compiler the build goes on without it and the same numpy code runs instead
(sandbox/model/kernels.py), giving the same results. ``-ffp-contract=off``: no fused multiply-add, so every
product and sum is rounded as numpy rounds it.
"""

import sys

from setuptools import Extension, setup

_FLAGS = [] if sys.platform == "win32" else ["-ffp-contract=off", "-fno-fast-math"]

setup(ext_modules=[Extension("sandbox.model._kernels", ["sandbox/model/_kernels.c"], extra_compile_args=_FLAGS,
                             optional=True)])
