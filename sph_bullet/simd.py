"""Vector instructions Numba does not emit by itself: the neighbour build's stream compaction.

The neighbour build tests each particle against the candidates of its cells (about 110 a
particle for the half lists at the dam break's density, 15 of them kept) and packs the kept
ones' indices into a row, in order. As a scalar loop the packing is a store and an add per
candidate whatever it keeps (``sel[k] = cid[q]; k += r2[q] < h2``); LLVM cannot vectorise it
because each store's address depends on the count so far, so it runs at 3-4 cycles a
candidate and dominates the build (1.0-1.2 ns of the 1.3-1.5 ns a candidate costs, against
0.28 ns for the vectorised distance pass).

``compact`` packs four candidates at a time, the classic SIMD left-pack (Lemire et al.,
"Stream VByte", and the AVX2 "left pack" of Intel's optimisation manual): the four distances'
comparison gives a 4-bit mask (``vcmppd`` + ``vmovmskpd``), the mask indexes a table of 16
lane permutations (``LEFT_PACK``), one ``vpermilps`` moves the kept indices to the front of a
four-lane vector, which is stored whole at ``sel[k]``, and ``k`` grows by the mask's popcount.
No branch and no per-candidate store: 0.51 against 1.23 ns a candidate with the distances
(microbenchmark, 112 candidates, 15.5 % kept, znver3). The result is the scalar loop's, entry
for entry (``tests/test_neighbors.py`` checks both against each other and the lists against
brute force).

It needs AVX (``vpermilps`` with a variable control). ``HAVE_AVX`` is read from the host as
LLVM sees it; without AVX, or when ``NUMBA_CPU_NAME`` points Numba at another CPU (a portable
cache), ``compact`` is the scalar loop. The buffers need 3 entries of slack past the
candidates (``sel``, ``r2s`` and ``cid`` are read or written four lanes at a time).
"""
from __future__ import annotations

import numpy as np
from llvmlite import binding as llvm_binding
from llvmlite import ir
from numba import njit, types
from numba.core import config
from numba.extending import intrinsic

LANES = 4  # candidates packed a step; the buffers' slack is LANES - 1


def _host_has_avx() -> bool:
    """Whether the code Numba compiles for this process may use AVX."""
    if config.CPU_NAME not in (None, "host") or config.CPU_FEATURES:
        return False  # Numba targets another CPU than this host's
    try:
        llvm_binding.initialize_native_target()
        features = llvm_binding.get_host_cpu_features()
        return bool(features.get("avx", False))
    except Exception:  # pragma: no cover - a host LLVM cannot describe
        return False


HAVE_AVX = _host_has_avx()


def _left_pack_table() -> np.ndarray:
    """``LEFT_PACK[4 m + t]``: the lane that goes to lane ``t`` when the mask is ``m`` (the set
    lanes in order, then lane 0 as filler; the filler lanes are overwritten by the next store
    or lie past the row's count)."""
    table = np.zeros((16, LANES), np.int32)
    for m in range(16):
        kept = [t for t in range(LANES) if m >> t & 1]
        table[m, :len(kept)] = kept
    return table.reshape(-1)


LEFT_PACK = _left_pack_table()


def _data(context, builder, ty, value):
    return context.make_array(ty)(context, builder, value).data


def _splat(builder, value, vty):
    i32 = ir.IntType(32)
    v = builder.insert_element(ir.Constant(vty, ir.Undefined), value, ir.Constant(i32, 0))
    zeros = ir.Constant(ir.VectorType(i32, vty.count), [0] * vty.count)
    return builder.shuffle_vector(v, ir.Constant(vty, ir.Undefined), zeros)


@intrinsic
def _select4(typingctx, sel, k, cid, xs, ys, zs, c, xi, yi, zi, h2, lanes, table):
    """``sel[k:k+4]`` <- those of ``cid[c:c+4]`` whose points ``(xs, ys, zs)[c:c+4]`` lie
    within ``sqrt(h2)`` of ``(xi, yi, zi)``, of the lanes set in ``lanes`` (15: all four), in
    order; returns ``k`` plus their count. Four lanes are stored whatever the count."""
    index = (types.uint32, types.int32)
    arrays = (sel, cid, xs, ys, zs, table)
    if not (all(isinstance(a, types.Array) for a in arrays) and sel.dtype in index
            and cid.dtype == sel.dtype and table.dtype == types.int32
            and all(a.dtype == types.float64 for a in (xs, ys, zs))
            and all(v == types.float64 for v in (xi, yi, zi, h2))):
        return None
    sig = types.intp(sel, types.intp, cid, xs, ys, zs, types.intp, xi, yi, zi, h2,
                     types.intp, table)

    def codegen(context, builder, signature, args):
        sel_, k_, cid_, xs_, ys_, zs_, c_, xi_, yi_, zi_, h2_, lanes_, table_ = args
        t = signature.args
        i32, i64 = ir.IntType(32), ir.IntType(64)
        v4d = ir.VectorType(ir.DoubleType(), 4)
        v4i = ir.VectorType(i32, 4)
        v4f = ir.VectorType(ir.FloatType(), 4)

        def load(ty, arr, value, at, align):
            ptr = builder.gep(_data(context, builder, arr, value), [at])
            return builder.load(builder.bitcast(ptr, ty.as_pointer()), align=align)

        r2 = None
        for ty, coords, centre in ((t[3], xs_, xi_), (t[4], ys_, yi_), (t[5], zs_, zi_)):
            d = builder.fsub(_splat(builder, centre, v4d), load(v4d, ty, coords, c_, 8))
            d2 = builder.fmul(d, d)
            r2 = d2 if r2 is None else builder.fadd(r2, d2)
        keep = builder.fcmp_ordered("<", r2, _splat(builder, h2_, v4d))
        mask = builder.and_(builder.zext(builder.bitcast(keep, ir.IntType(4)), i64), lanes_)
        control = load(v4i, t[12], table_, builder.mul(mask, ir.Constant(i64, LANES)), 4)
        ids = load(v4i, t[2], cid_, c_, 4)
        name = "llvm.x86.avx.vpermilvar.ps"
        permute = builder.module.globals.get(name) or ir.Function(
            builder.module, ir.FunctionType(v4f, [v4f, v4i]), name)
        packed = builder.call(permute, [builder.bitcast(ids, v4f), control])
        out = builder.gep(_data(context, builder, t[0], sel_), [k_])
        builder.store(builder.bitcast(packed, v4i), builder.bitcast(out, v4i.as_pointer()),
                      align=4)
        popcount = builder.module.declare_intrinsic("llvm.ctpop", [i64])
        return builder.add(k_, builder.call(popcount, [mask]))

    return sig, codegen


@njit(cache=True, inline="always")
def _select_avx(xi, yi, zi, cid, xs, ys, zs, q0, nc, h2, r2s, sel):
    k = 0
    for c in range(q0, nc - LANES + 1, LANES):
        k = _select4(sel, k, cid, xs, ys, zs, c, xi, yi, zi, h2, 15, LEFT_PACK)
    c = q0 + (nc - q0) // LANES * LANES
    if c < nc:  # the last lanes past nc keep nothing
        k = _select4(sel, k, cid, xs, ys, zs, c, xi, yi, zi, h2, (1 << (nc - c)) - 1,
                     LEFT_PACK)
    return k


@njit(cache=True, inline="always")
def select_scalar(xi, yi, zi, cid, xs, ys, zs, q0, nc, h2, r2s, sel):
    """``sel[:k]`` <- the ``cid[q]`` (q0 <= q < nc) whose points ``(xs, ys, zs)[q]`` lie within
    ``sqrt(h2)`` of (xi, yi, zi), in order; returns k. Two scalar loops: the distances into
    ``r2s`` (indexed from 0 whatever ``q0``; vectorised by LLVM), then a branch-free
    compaction (one store and one add a candidate)."""
    m = nc - q0
    for q in range(m):
        rx = xi - xs[q0 + q]
        ry = yi - ys[q0 + q]
        rz = zi - zs[q0 + q]
        r2s[q] = rx * rx + ry * ry + rz * rz
    k = 0
    for q in range(m):
        sel[k] = cid[q0 + q]
        k += r2s[q] < h2
    return k


# select(xi, yi, zi, cid, xs, ys, zs, q0, nc, h2, r2s, sel): as select_scalar, four candidates
# at a time and without r2s where the host has AVX.
select = _select_avx if HAVE_AVX else select_scalar
