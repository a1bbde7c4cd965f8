"""esp_cli.jit's patch of numba's IR inliner: one copy of the callee's scope per inlining, not one
per basic block, and the same compiled results (the step loop's bit-identity is checked by the
golden and acceptance tests; here a small function with many blocks)."""

from __future__ import annotations

import os

import pytest

pytestmark = pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="needs the compiler")


def _branchy(x):  # about 20 basic blocks and as many variables, inlined into its caller
    total = 0.0
    for i in range(8):
        if x > i:
            a = x - i
        else:
            a = i - x
        if a > 2.5:
            b = a * 0.5
        elif a > 1.0:
            b = a * a
        else:
            b = -a
        total += b
    return total


def _scope_copies_while_inlining() -> int:
    """Compile a fresh caller that inlines ``_branchy``; count the distinct scope copies numba makes
    meanwhile (through the Scope.__deepcopy__ that esp_cli.jit installs, which copies as
    copy.deepcopy would when no inlining shares its copies)."""
    from numba import njit
    from numba.core import ir

    from esp_cli import jit

    jit.load()
    installed = ir.Scope.__dict__["__deepcopy__"]
    made: dict[int, object] = {}  # id -> the copy (kept, so that no id is reused)

    def counting(self, memo):
        new = installed(self, memo)
        made[id(new)] = new
        return new

    inner = njit(inline="always")(_branchy)

    def outer(x):
        return inner(x) + 1.0

    ir.Scope.__deepcopy__ = counting  # a plain method, not a type slot: restored by assignment
    try:
        compiled = njit(outer)
        for x in (-3.0, 0.5, 2.0, 4.7, 9.0):
            assert compiled(x) == pytest.approx(_branchy(x) + 1.0, rel=1e-12)  # the same results as Python
    finally:
        ir.Scope.__deepcopy__ = installed
    return len(made)


def test_the_inliner_copies_the_callees_scope_twice_per_inlining_not_per_block():
    from numba.core import inline_closurecall

    from esp_cli import jit

    jit.load()
    assert getattr(inline_closurecall.InlineWorker.inline_ir, "__wrapped__", None) is not None, "patch not installed"
    copies = _scope_copies_while_inlining()
    # numba's inliner copies the callee's IR twice (the working copy and the unmutated one it returns):
    # with the patch two scope copies per inlining (4 measured with numba 0.68), without it one per block
    # per copy (48 measured: the next test)
    assert copies <= 4, copies


def test_without_the_patch_numba_copies_the_scope_per_block():
    """The count above can fail: numba's own inliner, the wrapper bypassed, copies it per block."""
    from numba.core import inline_closurecall

    from esp_cli import jit

    jit.load()
    wrapped = inline_closurecall.InlineWorker.inline_ir
    inline_closurecall.InlineWorker.inline_ir = wrapped.__wrapped__
    try:
        copies = _scope_copies_while_inlining()
    finally:
        inline_closurecall.InlineWorker.inline_ir = wrapped
    assert copies >= 30, copies
