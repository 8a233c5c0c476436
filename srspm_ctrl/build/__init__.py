"""Compiled code: C generation, the system compiler and the disk cache (:mod:`~srspm_ctrl.build.codegen`).

Every layer above compiles through here; standalone C for firmware is :mod:`srspm_ctrl.deploy`.
"""

from .codegen import CodegenOptions, CompiledFunctions, compile_functions

__all__ = ["CodegenOptions", "CompiledFunctions", "compile_functions"]
