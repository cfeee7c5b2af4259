"""Software prefetch: ask the CPU to start loading a particle's record before it is needed.

The records the event loop reads are chosen by an index, which the hardware prefetcher cannot
follow. Issuing those loads early lets their cache misses overlap instead of queueing behind
each other's arithmetic. There are these places:

- a prediction first prefetches all of its neighbours' records (``nl[i, q]``); at N = 10^5,
  η = 0.5, that made a prediction 18 % faster in a microbenchmark (N = 10^4: 6 %);
- the loop prefetches, one event ahead, what the next two events' particles (heap slots 1 and
  2) will read: their records, list rows, event records, anchors, skins and list lengths;
- when an event's partner becomes known (its code, read after the queue's top), the loop
  prefetches the same rows of the partner, and its mass and collision count, before it reads
  the partner's version; a prediction prefetches the event record of each new best partner,
  whose version its event will keep. With the bucket lists' links in arrays of their own
  (:class:`hsim.engine.fast.FastEngine`), these made the loop 1.03× as fast at N = 10^4 (η = 0.2 and
  0.5), 1.07× at 10^5, η = 0.2, 1.08–1.14× at 10^5, η = 0.5, and 1.03× at 10^6, η = 0.4;
  ~1 % slower at 10^3 (both versions in one process, windows alternated);
- a cell scan prefetches the anchors of all its candidates (the rows of its cells, copied
  into one buffer) before it tests them.
- from 2^16 particles on (``FastEngine.deep``), when the records no longer fit in the caches,
  the loop goes one event further: slots 1 and 2 hold the next event's particle, whose list
  row and event record were started an event ago (slots 1-6 hold the event after next, and
  get the rows above), so it starts that particle's neighbours' records and its partner's
  rows a whole event ahead, and a popped partner's neighbours' records at once. At
  N = 10^6, η = 0.4 that measured 1.026 in eight processes (0.994–1.056), at 10^5, η = 0.2
  1.033 (four, 1.027–1.048); at 10^4 the same code cost 4 % (0.957), so smaller systems do
  without it.

A prefetch never changes a result: it is only a hint, and nothing is written.
"""
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic


@intrinsic
def prefetch_row(typingctx, arr, idx):
    """Prefetch the cache line of ``arr[idx, 0]``, or of ``arr[idx]`` for a 1D array of any
    layout (``llvm.prefetch``: read, high locality)."""
    if not isinstance(arr, types.Array) or arr.ndim not in (1, 2) \
            or not isinstance(idx, types.Integer):
        return None
    sig = types.void(arr, idx)

    def codegen(context, builder, signature, args):
        aryty, idxty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        row = context.cast(builder, args[1], idxty, types.intp)
        where = [row] + [context.get_constant(types.intp, 0)] * (aryty.ndim - 1)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, where, wraparound=False)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, 0), ir.Constant(i32, 3),
                          ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen
