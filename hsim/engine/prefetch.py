"""Software prefetch: ask the CPU to start loading a particle's record before it is needed.

The records the event loop reads are chosen by an index, which the hardware prefetcher cannot
follow. Issuing those loads early lets their cache misses overlap instead of queueing behind
each other's arithmetic. There are three places:

- a prediction first prefetches all of its neighbours' records (``nl[i, q]``); at N = 10^5,
  η = 0.5, that made a prediction 18 % faster in a microbenchmark (N = 10^4: 6 %);
- the loop prefetches the records and list rows of the next two events' particles (heap slots
  1 and 2), one event ahead;
- a cell scan prefetches the anchors of all its candidates (the rows of its cells, copied
  into one buffer) before it tests them.

A prefetch never changes a result: it is only a hint, and nothing is written.
"""
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic


@intrinsic
def prefetch_row(typingctx, arr, idx):
    """Prefetch the cache line of ``arr[idx, 0]`` (``llvm.prefetch``: read, high locality)."""
    if not isinstance(arr, types.Array) or arr.ndim != 2 or not isinstance(idx, types.Integer):
        return None
    sig = types.void(arr, idx)

    def codegen(context, builder, signature, args):
        aryty, idxty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        row = context.cast(builder, args[1], idxty, types.intp)
        zero = context.get_constant(types.intp, 0)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [row, zero],
                                       wraparound=False)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, 0), ir.Constant(i32, 3),
                          ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen
