"""Two costs of Taichi 1.7.4's Python front end removed, with the same results.

Taichi turns every kernel into IR again in every process (its offline cache skips only the LLVM
step), and two helpers of that front end do work that is thrown away in the common case:

* ``kernel_impl._inside_class`` runs at every ``@ti.kernel`` and ``@ti.func`` decoration to ask
  whether the function is defined in a class body. It reads the caller's source line through
  ``inspect.getframeinfo``, whose module lookup walks every entry of ``sys.modules`` (thousands
  once matplotlib and pandas are loaded). The same line comes from ``linecache`` directly.
* ``ASTTransformerContext.get_pos_info`` runs for every AST node the front end visits and
  formats the node's source with ``textwrap`` for an error message that is only shown if that
  node fails to compile. Here it formats the same header, source line and caret marker with
  plain string operations (long lines are no longer wrapped at 80 columns).

Measured on the medium column's serial step kernel and its field uploads (2-core AMD EPYC,
busy machine, CPU time of the front end): 0.41-0.47 s without, 0.21-0.23 s with. :func:`install`
patches only Taichi 1.7.4 (the version tcement pins) and only once; any other version is left
alone.
"""

from __future__ import annotations

import linecache
import sys

_INSTALLED = False
#: Taichi's own functions, kept by :func:`install` (the tests compare against them).
ORIGINAL: dict = {}


def _inside_class(level_of_class_stackframe):
    """Whether the frame ``level_of_class_stackframe`` up is a class body being defined (its
    current line starts with ``class`` or ``@...data_oriented``), as Taichi's own version."""
    from taichi.lang import kernel_impl

    try:
        frame = sys._getframe(level_of_class_stackframe)  # counted from here, as in Taichi's
        line = linecache.getline(frame.f_code.co_filename, frame.f_lineno).strip()
    except (ValueError, AttributeError):
        return False
    return any(p.match(line) for p in kernel_impl._KERNEL_CLASS_STACKFRAME_STMT_RES)


def _get_pos_info(self, node):
    """'File "...", line N, in f:' then the node's first source line and a caret marker."""
    msg = f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'
    code = self.src[node.lineno - 1]
    start = self.indent + node.col_offset
    end = self.indent + node.end_col_offset if node.end_lineno == node.lineno else len(code.rstrip())
    return msg + code + "\n" + " " * start + "^" * max(1, end - start) + "\n"


def install() -> bool:
    """Patch Taichi's front end (see the module doc). Returns whether the patches are in place."""
    global _INSTALLED
    if _INSTALLED:
        return True
    import taichi as ti
    from taichi.lang import kernel_impl
    from taichi.lang.ast import ast_transformer_utils

    if tuple(getattr(ti, "__version__", ())) != (1, 7, 4):
        return False
    ctx = getattr(ast_transformer_utils, "ASTTransformerContext", None)
    if not hasattr(kernel_impl, "_inside_class") or ctx is None or not hasattr(ctx, "get_pos_info"):
        return False
    ORIGINAL.update(inside_class=kernel_impl._inside_class, get_pos_info=ctx.get_pos_info)
    kernel_impl._inside_class = _inside_class
    ctx.get_pos_info = _get_pos_info
    _INSTALLED = True
    return True
