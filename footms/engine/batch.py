"""A compiled CasADi function evaluated at many frames, numpy in and numpy out.

:func:`evaluate_frames` maps a function over N frames (``Function.map``,
serial) and passes numpy memory straight to CasADi (``Function.buffer``):
no conversion of the inputs to ``DM`` and of the outputs back, which for a
muscle model's moment arms (92 x 23 per frame, 95 frames) costs three times
the evaluation itself. The numbers are the function's own, bit for bit.
"""
from __future__ import annotations

import weakref
from typing import Sequence

import casadi as ca
import numpy as np

__all__ = ["evaluate_frames"]

#: mapped functions (``Function.map`` costs milliseconds for a large function): f -> {n: f mapped
#: over n frames}; an entry goes when the caller lets go of ``f``
_MAPS: "weakref.WeakKeyDictionary[ca.Function, dict[int, ca.Function]]" = weakref.WeakKeyDictionary()


def _mapped(f: ca.Function, n: int) -> ca.Function:
    if n == 1:
        return f
    try:
        maps = _MAPS.setdefault(f, {})
    except TypeError:  # a Function that cannot be referenced weakly: map it each time
        return f.map(n, "serial")
    fm = maps.get(n)
    if fm is None:
        fm = maps[n] = f.map(n, "serial")
    return fm


def _dense_in(f: ca.Function) -> bool:
    return all(f.sparsity_in(i).is_dense() for i in range(f.n_in()))


def evaluate_frames(f: ca.Function, args: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Evaluate ``f`` at N frames.

    Parameters
    ----------
    f : casadi.Function
        Dense inputs; input ``i`` of shape ``f.size_in(i)`` = (r_i, c_i).
    args : sequence of (N, r_i * c_i) float
        One row per frame: input ``i`` at that frame, column-major when c_i > 1
        (the units of ``f``'s inputs).

    Returns
    -------
    list of (N, r_j * c_j) float
        Output ``j`` at each frame, one row per frame, dense (structural
        zeros filled in), column-major when c_j > 1 (the units of ``f``'s
        outputs).
    """
    if not _dense_in(f):
        raise ValueError(f"{f.name()}: evaluate_frames needs dense inputs")
    if len(args) != f.n_in():
        raise ValueError(f"{f.name()} takes {f.n_in()} inputs, got {len(args)}")
    n = int(np.shape(args[0])[0])
    ins = []
    for i, a in enumerate(args):
        a = np.ascontiguousarray(a, dtype=float)
        if a.shape != (n, f.numel_in(i)):
            raise ValueError(f"{f.name()} input {i}: expected ({n}, {f.numel_in(i)}), got {a.shape}")
        ins.append(a)
    if n == 0:
        return [np.zeros((0, f.numel_out(j))) for j in range(f.n_out())]
    buf, run = _mapped(f, n).buffer()
    for i, a in enumerate(ins):
        if a.size:
            buf.set_arg(i, memoryview(a.reshape(-1)))
    nz = []
    for j in range(f.n_out()):
        out = np.zeros(n * f.nnz_out(j))
        if out.size:
            buf.set_res(j, memoryview(out))
        nz.append(out)
    run()
    if buf.ret():
        raise RuntimeError(f"{f.name()}: evaluation failed (CasADi return code {buf.ret()})")
    res = []
    for j, out in enumerate(nz):
        sp = f.sparsity_out(j)
        if sp.is_dense():
            res.append(out.reshape(n, -1))
        else:
            full = np.zeros((n, sp.numel()))
            full[:, np.asarray(sp.find(), dtype=np.intp)] = out.reshape(n, -1)
            res.append(full)
    return res
