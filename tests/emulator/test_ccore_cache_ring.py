"""The compiled timing model's cache timeline (RES_CACHE) is cleared as the ring's window moves
only once a cache hit has taken a slot in it (emulator/_ccore/timing.c busy_clear): a loop run
from external memory with the cache on, thousands of cycles (the 2048-cycle ring wraps several
times), must end as on the Python core, the reference: cycles, instructions, registers, causes,
hits.  (Were the cache timeline not cleared, a wrapped cycle would find the slots of 2048 cycles
before taken, and the fetches would wait: "memory" cycles the Python core does not have.)"""
import pytest

from emulator import bench, ccore
from emulator.bus import RAM0_START, RAM1_START

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

LOOP = """
        .text
start:  or 0800h, st            ; ST CE: the cache on
        ldi 0, r0
loop:   ldi *ar0++, r2
        addi r2, r0
        sti r0, *ar2++(1)
        db ar1, loop
        idle
"""


def _end(core):
    cpu = bench._machine(LOOP, True, 2, core)            # code on the external bus, 2 waits
    cpu.set_reg("ar1", 1000)
    cpu.set_reg("ar0", RAM0_START)
    cpu.set_reg("ar2", RAM1_START)
    reason = cpu.run(100_000)
    t = cpu.timing
    hits = t.cache.hits if core == "python" else t.state()["hits"]
    return reason, cpu.cycles, cpu.instructions, list(cpu.r), dict(t.totals), hits


def test_cached_loop_from_external_memory_same_on_both_cores():
    py, c = _end("python"), _end("c")
    assert py[0] == "idle"
    assert py[1] > 3 * 2048                     # the ring wrapped
    # DB runs the loop 1001 times (AR1 1000 down to -1): 4 x 1001 fetches, the first pass's 4 miss
    assert py[5] == 4 * 1001 - 4
    assert py[4]["memory"] == 0
    assert c == py
