"""The firmware core in single precision: every float it makes rounded to IEEE float32.

MicroPython on the RP2040 computes in single precision; CPython (and the host MicroPython build
the other tests use) in double. This loads a second copy of the firmware package,
``losavoid_fw32``, whose modules are the same source rewritten so that every float literal, every
arithmetic result (``+ - * / // % **``, unary minus, augmented assignment) and every ``math.*`` or
``float()`` result passes through ``f32``, the nearest float32 (overflow to +-inf, as the board
does). The codec has no floating-point arithmetic and is shared with the double copy.
"""

from __future__ import annotations

import ast
import sys
import types
from pathlib import Path

import numpy as np

FIRMWARE = Path(__file__).parents[1] / "firmware" / "losavoid_fw"
PACKAGE = "losavoid_fw32"
ROUNDED = ("config", "control", "sabertooth", "core", "hal_check")


def f32(x):
    """``x`` rounded to the nearest float32 if it is a float; anything else unchanged."""
    if type(x) is float:
        with np.errstate(over="ignore"):
            return float(np.float32(x))
    return x


def _wrap(node: ast.expr) -> ast.expr:
    return ast.copy_location(
        ast.Call(func=ast.Name(id="_fw_f32", ctx=ast.Load()), args=[node], keywords=[]), node
    )


class _Rounding(ast.NodeTransformer):
    def visit_Constant(self, node: ast.Constant) -> ast.expr:
        return _wrap(node) if type(node.value) is float else node

    def visit_BinOp(self, node: ast.BinOp) -> ast.expr:
        self.generic_visit(node)
        return _wrap(node)

    def visit_UnaryOp(self, node: ast.UnaryOp) -> ast.expr:
        self.generic_visit(node)
        return _wrap(node) if isinstance(node.op, ast.USub | ast.UAdd) else node

    def visit_Call(self, node: ast.Call) -> ast.expr:
        self.generic_visit(node)
        f = node.func
        is_math = isinstance(f, ast.Attribute) and getattr(f.value, "id", "") == "math"
        if is_math or (isinstance(f, ast.Name) and f.id == "float"):
            return _wrap(node)
        return node

    def visit_AugAssign(self, node: ast.AugAssign) -> ast.stmt:
        self.generic_visit(node)
        load = _as_load(node.target)
        value = _wrap(ast.BinOp(left=load, op=node.op, right=node.value))
        return ast.copy_location(ast.Assign(targets=[node.target], value=value), node)


def _as_load(target: ast.expr) -> ast.expr:
    new = ast.parse(ast.unparse(target), mode="eval").body
    return ast.copy_location(new, target)


def load() -> types.ModuleType:
    """The float32 copy of the firmware package (loaded once per process)."""
    if PACKAGE in sys.modules:
        return sys.modules[PACKAGE]
    import losavoid_fw.codec

    pkg = types.ModuleType(PACKAGE)
    pkg.__path__ = []
    sys.modules[PACKAGE] = pkg
    sys.modules[f"{PACKAGE}.codec"] = losavoid_fw.codec
    pkg.codec = losavoid_fw.codec
    for name in ROUNDED:
        path = FIRMWARE / f"{name}.py"
        tree = ast.fix_missing_locations(_Rounding().visit(ast.parse(path.read_text())))
        mod = types.ModuleType(f"{PACKAGE}.{name}")
        mod.__package__ = PACKAGE
        mod.__file__ = str(path)
        mod.__dict__["_fw_f32"] = f32
        sys.modules[mod.__name__] = mod
        exec(compile(tree, str(path), "exec"), mod.__dict__)
        setattr(pkg, name, mod)
    return pkg
