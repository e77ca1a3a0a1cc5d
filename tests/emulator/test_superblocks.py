"""The Python core's superblocks (emulator/cpu.py SUPERBLOCKS, CPU._block) against the same core
one instruction at a time (CPU.superblocks off): the same programs run both ways must end every
run step with the same registers, PC, cycles and instruction count, the same timing-model totals,
budget log and profile (the same dict, key order included), memory and violations - and the
blocks must actually have run.  The reference is the one-instruction path, which
tests/emulator/test_timing*.py, test_cpu*.py and the lockstep tests check against TI's rules and
the compiled core.  Blocks are built at their first visit here (BLOCK_HOT = 1) so that short
programs use them."""
import random

import pytest

from emulator import bench
from emulator import cpu as cpu_mod
from emulator.bus import RAM0_START, RAM1_START
from tests.emulator.boardruns import assert_same_end, firmware_board, run_in_steps


@pytest.fixture(autouse=True)
def _hot_at_once(monkeypatch):
    monkeypatch.setattr(cpu_mod, "BLOCK_HOT", 1)
    # traces at a branch target's second visit (the first gives the branches' ways)
    monkeypatch.setattr(cpu_mod, "TRACE_HOT", 2)


def _state(cpu):
    t = cpu.timing
    return (list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions, bool(cpu.idle),
            dict(t.totals) if t is not None else None, t.instructions if t is not None else None,
            list(cpu.violations), cpu.last_halt)


def _profile_items(cpu):
    return sorted(cpu.profile.items()) if cpu.profile is not None else None


def _board(on: bool, seconds: float, timing: bool):
    board = firmware_board("python", timing)
    board.cpu.superblocks = on
    return board, run_in_steps(board, seconds, 0.02, _state)


@pytest.mark.parametrize("timing,seconds", [(True, 1.0), (False, 0.6)])
def test_firmware_on_the_board_same_with_and_without_superblocks(timing, seconds, monkeypatch):
    monkeypatch.setattr(cpu_mod, "BLOCK_HOT", 4)
    on, steps_on = _board(True, seconds, timing)
    off, steps_off = _board(False, seconds, timing)
    assert off.cpu.block_instructions == 0
    assert on.cpu.block_instructions > 0.5 * on.cpu.instructions
    assert steps_on == steps_off
    assert_same_end(on, off, seconds, profile=_profile_items)


@pytest.mark.parametrize("kind", ["int", "float"])
@pytest.mark.parametrize("timing,waits", [(False, 0), (True, 0), (True, 2)])
def test_bench_kernels_same_with_and_without_superblocks(kind, timing, waits):
    out = []
    for on in (True, False):
        cpu = bench.kernel(kind, 300, timing, waits, "python")
        cpu.superblocks = on
        cpu.enable_budget_log()
        reason = cpu.run(2_000_000)
        out.append((reason, _state(cpu), _profile_items(cpu), cpu.block_instructions))
    assert out[0][:3] == out[1][:3]
    assert out[0][0] == "idle"
    # the integer kernel's loop is a straight run up to its DB (the float one repeats a block
    # with RPTB: cut at its end; its two-operand reads leave the steady shape, timed); from
    # external memory the timed blocks are the steady path's
    if not timing or waits:
        assert out[0][3] > (0.5 * out[0][1][3] if kind == "int" or not timing else 0)
    assert out[1][3] == 0


PROGRAM = """
        .text
        .word start
        .word isr               ; INT0's vector (word 1, microprocessor mode)
start:  ldi 20, rc
        rptb e1
        addi 1, r0
        addi r0, r1
        xor r1, r2
        sti r2, *ar2++(1)
e1:     addi 2, r3
        ldi 9, ar1
loop:   addi 1, r4
        brd next
        addi 1, r5
        addi 1, r6
        addi 1, r6
        addi 1, r5
next:   ldi *ar6, r0
        sti r0, *ar5
        addi 1, r1
tgt:    addi 100, r2
        addi 3, r4
        ldi *ar2--(1), r3
        mpyi r3, r4
        db ar1, loop
done:   idle
        br done
alt:    addi 1000, r2
isr:    addi 1, r7
        push r0
        pop r0
        reti
"""


def _bare_program(source: str, where: str, timing: bool, waits: int):
    """`source` assembled and loaded into a bare Python machine (external memory with `waits`
    wait states, ideal memory when 0), reset, its PC at `start`: (cpu, bus, symbols)."""
    from emulator.asm import assemble
    from emulator.run import bare_reset, build_bare, load_into
    res = assemble(source, where)
    assert not res.errors, res.errors
    sym = {k: v.value for k, v in res.image.symbols.items()}
    bus, sched, cpu = build_bare(timing=timing, external=waits > 0, wait_states=waits,
                                 core="python")
    load_into(bus, res.image)
    bare_reset(cpu)
    cpu.pc = sym["start"]
    return cpu, bus, sym


def _program_machine(on: bool, timing: bool, waits: int, switch: str = "superblocks"):
    cpu, bus, sym = _bare_program(PROGRAM, "<superblocks>", timing, waits)
    _switch(cpu, switch, on)
    cpu.set_reg("ar2", RAM1_START)
    cpu.set_reg("ar5", sym["tgt"])
    cpu.set_reg("ar6", sym["alt"])
    cpu.set_reg("sp", RAM0_START + 0x100)
    cpu.set_reg("ie", 1)
    cpu.set_reg("st", 0x2000)                             # GIE
    cpu.enable_budget_log()
    for c in (37, 151, 402, 777, 1201, 1733):
        cpu.sched.at(c, cpu.request_interrupt, 0)
    return cpu


def _program(on: bool, timing: bool, waits: int, chunk, switch: str = "superblocks"):
    cpu = _program_machine(on, timing, waits, switch)
    states = []
    if chunk is None:
        reason = cpu.run(200_000)
    else:
        for _ in range(1_000):
            reason = cpu.run(chunk)
            states.append(_state(cpu))
            if reason is not None:
                break
    return cpu, reason, states


@pytest.mark.parametrize("timing,waits", [(False, 0), (True, 0), (True, 2)])
@pytest.mark.parametrize("chunk", [None, 5])
def test_interrupts_rptb_delayed_branch_self_modifying_code(timing, waits, chunk):
    """RPTB, a delayed branch, a store into a later instruction of the same straight run, INT0
    taken six times at fixed cycles, runs of a few cycles each (a block may not run past the
    run's end): the same both ways."""
    on, r_on, s_on = _program(True, timing, waits, chunk)
    off, r_off, s_off = _program(False, timing, waits, chunk)
    _same_program_ends(on, off, r_on, r_off, s_on, s_off)
    if not timing or waits:
        assert on.block_instructions > 0


def _same_program_ends(on, off, r_on, r_off, s_on, s_off) -> None:
    """PROGRAM's two runs ended alike: halt reason, registers, the steps' states, the profile in
    key order, the log, RAM1's words, and the hand-worked values."""
    assert r_on == r_off and r_on in (None, "idle")
    assert _state(on) == _state(off)
    assert s_on == s_off
    assert _profile_items(on) == _profile_items(off)
    assert on.take_log() == off.take_log()
    assert [on.bus.peek(RAM1_START + k) for k in range(24)] == \
        [off.bus.peek(RAM1_START + k) for k in range(24)]
    _hand_values(on)


def _hand_values(cpu):
    """PROGRAM's registers by hand: 21 RPTB passes (RC = 20) of R0 += 1, R1 += R0, R2 ^= R1;
    then ten loop passes (DB with AR1 = 9), each R1 += 1, R2 += 1000 (the stored ADDI 1000, not
    the ADDI 100 it replaced), R5 += 1 and R6 += 2 (the delay slots; the ADDI after them is
    skipped); R7: the six interrupts."""
    r0 = r1 = r2 = 0
    for _ in range(21):
        r0 += 1
        r1 += r0
        r2 ^= r1
    m = 0xFFFFFFFF
    assert cpu.r[1] & m == r1 + 10
    assert cpu.r[2] & m == r2 + 10 * 1000
    assert cpu.r[5] & m == 10 and cpu.r[6] & m == 20
    assert cpu.r[7] & m == 6


@pytest.mark.parametrize("timing,waits", [(False, 0), (True, 2)])
def test_self_modified_instruction_runs_as_written(timing, waits):
    """The store and the instruction it replaces are in one straight run (one block): the
    stored instruction runs from the first pass on."""
    cpu, reason, _ = _program(True, timing, waits, None)
    assert reason in (None, "idle")
    assert cpu.block_instructions > 0
    _hand_values(cpu)


@pytest.mark.parametrize("timing", [0, 1, 2])
def test_random_streams_same_with_and_without_superblocks(timing):
    """The lockstep tests' random instruction streams (every form), looped, run whole."""
    from tests.emulator.test_ccore_lockstep import stream_both_ways
    rng = random.Random(timing + 31)
    ran = 0

    def switch(cpu, on):
        cpu.superblocks = on
        cpu.enable_budget_log()

    def ends(bus, cpu, reason):
        nonlocal ran
        ran += cpu.block_instructions         # (0 with superblocks off)
        return (reason, _state(cpu), _profile_items(cpu), cpu.take_log(),
                [bus.peek(RAM0_START + k) for k in range(0, 0x800, 7)])
    for n in range(6):
        with_blocks, without = stream_both_ways(rng, n, timing, switch, 1500, ends)
        assert with_blocks == without, n
    # timed from ideal memory the loop charges instructions itself: blocks are the steady
    # path's (external fetches) only
    assert ran > 0 if timing != 1 else ran == 0


def test_snapshot_restore_with_superblocks():
    """A bare machine's snapshot taken mid-run and put back: the run from there ends as it did
    (the blocks built before the restore are dropped and built again) and as without blocks."""
    from emulator import snapshot
    ends = []
    for on in (True, False):
        cpu, reason, _ = _program(on, True, 2, None)          # the reference end state
        ends.append(_state(cpu))
    cpu = _program_machine(True, True, 2)
    cpu.run(400)
    snap = snapshot.take(cpu, cpu.bus, cpu.sched)
    cpu.run(200_000)
    first = _state(cpu)
    snapshot.restore(snap)
    cpu.run(200_000)
    assert _state(cpu) == first
    # (the reference ran 200,000 cycles from the start, this one 400 more: the same program)
    keep = (0, 1, 3, 5, 6)
    assert [first[k] for k in keep] == [ends[0][k] for k in keep] == [ends[1][k] for k in keep]
    assert cpu.block_instructions > 0


# -- the timed loop's other fast paths, each against the same loop without it -----------------
#: the instance switches of emulator/cpu.py LAZY_STEADY (the steady path's model state kept in
#: locals, its own inner loop), INLINE_TIMED_RAM (timed handlers access internal RAM inline) and
#: PLACE_FETCH_ONLY (TimingModel.place_fetch), QUIET_REGISTER_WRITES (fewer calls for
#: attention) and AFTER_READ (the instruction after an external read placed by the loop)
TIMED_SWITCHES = ("lazy_steady", "inline_ram", "place_fetch_only", "quiet_wreg",
                  "model.sorted_prune", "model.ext_full_run", "traces", "after_read")


def _switch(cpu, switch: str, on: bool) -> None:
    """A CPU switch, or the timing model's ("model.<name>": SORTED_PRUNE, EXT_FULL_RUN)."""
    if switch.startswith("model."):
        setattr(cpu.timing, switch[6:], on)
    else:
        setattr(cpu, switch, on)


def _model_state(cpu):
    """The timing model's pipeline state and timelines (what the lazy state stands for)."""
    t = cpu.timing
    return (t._ee, t._d_prev, t._r_prev, t._e_prev, t._ext_hw, t._fetch_after,
            [dict(b) for b in t._busy], [dict(b) for b in t._dma], dict(t._ready) if isinstance(t._ready, dict)
            else list(t._ready), t.steady_instructions)


def _inlined(cpu) -> bool:
    """Some compiled handler accesses internal RAM inline (INLINE_TIMED_RAM's source)."""
    return any("_irp" in e[0].__code__.co_names or "_iwp" in e[0].__code__.co_names
               for e in cpu.code.values())


def _ran(cpu, switch: str) -> bool:
    if switch == "lazy_steady":
        return cpu.timing.steady_instructions > 0
    if switch == "place_fetch_only":
        return cpu.timing.instructions > cpu.timing.steady_instructions
    if switch == "quiet_wreg" or switch.startswith("model.") or switch == "after_read":
        return True                 # (the board test counts the calls for attention; READS
        #                             below and the board test count AFTER_READ's)
    if switch == "traces":
        return cpu.block_instructions > 0
    return _inlined(cpu)


@pytest.mark.parametrize("switch", TIMED_SWITCHES)
def test_firmware_on_the_board_same_both_ways(switch):
    """The firmware on the board, timed, the budget log on, in steps of 20 ms: every step's
    registers, cycles, model totals and pipeline state the same with the path and without."""
    ends = []
    fetch_only = [0, 0]
    attention = [0, 0]
    for on in (True, False):
        board = firmware_board("python", True)
        _switch(board.cpu, switch, on)
        model = board.cpu.timing
        place_fetch = model.place_fetch

        def counted(*args, k=int(on), f=place_fetch):
            fetch_only[k] += 1
            return f(*args)
        model.place_fetch = counted
        call = board.cpu._attention

        def called(k=int(on), f=call):
            attention[k] += 1
            f()
        board.cpu._attention = called
        steps = run_in_steps(board, 0.6, 0.02, lambda cpu: (_state(cpu), _model_state(cpu)))
        ends.append((board, steps))
    (on, s_on), (off, s_off) = ends
    if switch == "place_fetch_only":
        # (fewer since the loop places the instructions after external accesses, AFTER_READ)
        assert fetch_only[1] > 200 and fetch_only[0] == 0
    if switch == "quiet_wreg":
        assert attention[1] < attention[0] - 1000
    if switch == "after_read":
        # the device reads and EPROM constants: the next instruction no longer goes to the model
        assert on.cpu.after_read_placed > 1000 and off.cpu.after_read_placed == 0
        assert fetch_only[1] < fetch_only[0] - 1000      # (index 1: on)
    assert s_on == s_off
    assert_same_end(on, off, 0.6, profile=_profile_items)
    assert on.cpu.timing.steady_instructions > 0.5 * on.cpu.instructions
    if switch == "inline_ram":
        assert _inlined(on.cpu) and not _inlined(off.cpu)
    if switch == "traces":
        # most of the firmware runs in traces, which go on through branches (TRACE_HOT 2)
        assert on.cpu.block_instructions > 0.4 * on.cpu.instructions
        assert on.cpu.trace_guard_exits > 0 and off.cpu.block_instructions == 0


@pytest.mark.parametrize("switch", TIMED_SWITCHES)
@pytest.mark.parametrize("waits", [0, 2])
@pytest.mark.parametrize("chunk", [None, 5])
def test_timed_switches_on_interrupts_rptb_delayed_branch_self_modifying_code(switch, waits,
                                                                             chunk):
    """PROGRAM (see above) timed, run whole and in runs of a few cycles: the same both ways."""
    on, r_on, s_on = _program(True, True, waits, chunk, switch)
    off, r_off, s_off = _program(False, True, waits, chunk, switch)
    assert _model_state(on) == _model_state(off)
    _same_program_ends(on, off, r_on, r_off, s_on, s_off)
    if waits:
        assert _ran(on, switch)


@pytest.mark.parametrize("switch", TIMED_SWITCHES)
@pytest.mark.parametrize("timing", [1, 2])
def test_timed_switches_on_random_streams(switch, timing):
    """The lockstep tests' random instruction streams (every form), looped, timed from ideal
    and from external memory: the same both ways."""
    from tests.emulator.test_ccore_lockstep import CODE, pick_word, stream_machine
    rng = random.Random(timing + 57)
    for n in range(4):
        code = [pick_word(rng) for _ in range(40)] + [0x60000000 | CODE]     # ... BR CODE
        ends = []
        for on in (True, False):
            bus, sched, cpu = stream_machine(code, n, timing, "python")
            _switch(cpu, switch, on)
            cpu.enable_budget_log()
            reason = cpu.run(1500)
            ends.append((reason, _state(cpu), _model_state(cpu), _profile_items(cpu),
                         cpu.take_log(), [bus.peek(RAM0_START + k) for k in range(0, 0x800, 7)]))
        assert ends[0] == ends[1], n


@pytest.mark.parametrize("switch", TIMED_SWITCHES)
@pytest.mark.parametrize("kind", ["int", "float"])
@pytest.mark.parametrize("waits", [0, 2])
def test_timed_switches_on_bench_kernels(switch, kind, waits):
    out = []
    for on in (True, False):
        cpu = bench.kernel(kind, 300, True, waits, "python")
        _switch(cpu, switch, on)
        cpu.enable_budget_log()
        reason = cpu.run(2_000_000)
        out.append((reason, _state(cpu), _model_state(cpu), _profile_items(cpu)))
    assert out[0] == out[1]
    assert out[0][0] == "idle"


def _untimed_board_both_ways(switch: str):
    """The firmware on the untimed Python board, 0.4 s in 20 ms steps, with the CPU attribute
    `switch` on and off: the same after every step and at the end; the board with it on."""
    ends = []
    for on in (True, False):
        board = firmware_board("python", False)
        setattr(board.cpu, switch, on)
        ends.append((board, run_in_steps(board, 0.4, 0.02, _state)))
    (on, s_on), (off, s_off) = ends
    assert s_on == s_off
    assert_same_end(on, off, 0.4, profile=_profile_items)
    return on


def test_quiet_register_writes_untimed_board():
    """QUIET_REGISTER_WRITES in the untimed loop: the firmware on the board the same both ways."""
    _untimed_board_both_ways("quiet_wreg")



# -- AFTER_READ: the instruction after an external read ------------------------------------------
#: code and data in external memory with 2 wait states: external reads (direct and indirect), each
#: followed by an instruction of one kind; PASSES times round, then IDLE
READS = """
        .text
        .word start
start:  ldi {passes}, ar1
loop:   ldi @c1, r0             ; an external read ...
        addi r0, r1             ; ... then registers only (placed by the loop)
        ldi *ar3, r2
        ldi *ar2, r4            ; an internal read (the loop)
        ldi *ar3, r5
        sti r5, *ar2++(1)       ; an internal write (the loop)
        ldi @cp, ar0            ; AR0 read ...
        ldi *ar0, r6            ; ... and used at once: no stall after the read (the loop)
        ldi @c1, r0
        ldi @c2, r7             ; an external read after one (the loop), followed by
        addi 1, r7              ; registers only (the loop)
        ldi @c1, r0
        ldi *ar2, r1 || ldi *ar4, r3    ; two accesses (the model)
        sti r0, @c3             ; an external write (the loop) ...
        addi 2, r7              ; ... then registers only (the loop)
        sti r7, @c3             ; (the loop)
        ldi *ar2, r4            ; an internal read (the loop)
        sti r1, @c3             ; (the loop)
        sti r2, @c3             ; a write after a write (the model)
        ldi @c1, r0             ; (the model: the pipeline is not steady after it)
        sti r0, @c3             ; a write right after a read (the model)
        ldi @c1, r0
        db ar1, loop            ; a flushing one (the model)
        idle
c1:     .word 5
c2:     .word 7
cp:     .word 0x809c10
c3:     .word 0
"""
#: what READS's loop places each pass with AFTER_READ: six instructions after a read (ADDI,
#: LDI, STI, LDI, LDI, ADDI), three writes and the two after them
READS_PLACED = 11
#: of those, the writes (placed alone, without the instruction before or after them)
READS_WRITES = 3


def _reads_machine(on: bool, passes: int):
    cpu, bus, sym = _bare_program(READS.format(passes=passes - 1), "<reads>", True, 2)
    cpu.after_read = on
    cpu.set_reg("ar2", RAM1_START)
    cpu.set_reg("ar3", sym["c2"])
    cpu.set_reg("ar4", RAM1_START + 0x20)
    cpu.enable_budget_log()
    return cpu


@pytest.mark.parametrize("chunk", [None, 3, 8])
def test_after_read_same_both_ways(chunk):
    """READS timed, whole and in runs of a few cycles (a run may end between the read and the
    next instruction): every state, the model's state and totals the same with AFTER_READ and
    without; whole, the loop placed READS_PLACED instructions a pass, and none without it.  In
    runs of 3 cycles each run holds one instruction (each takes 3 or more), so an access's
    state never reaches the next one: the loop places the writes only."""
    ends = []
    for on in (True, False):
        cpu = _reads_machine(on, 6)
        states = []
        for _ in range(2_000):
            reason = cpu.run(chunk or 100_000)
            states.append(_state(cpu))
            if reason is not None:
                break
        ends.append((cpu, reason, states))
    (on, r_on, s_on), (off, r_off, s_off) = ends
    assert r_on == r_off == "idle"
    assert s_on == s_off
    assert _model_state(on) == _model_state(off)
    assert on.timing.totals == off.timing.totals
    assert on.timing.instructions == off.timing.instructions
    assert _profile_items(on) == _profile_items(off)
    assert off.after_read_placed == 0
    if chunk is None:
        assert on.after_read_placed == 6 * READS_PLACED
    elif chunk == 3:
        assert on.after_read_placed == 6 * READS_WRITES
    else:
        assert on.after_read_placed > 0
    # by hand: R7 = C2 + 1 + 2 and R5 = C2 each pass; C3 the last store, R0 = C1
    assert on.r[7] & 0xFFFFFFFF == 10 and on.r[5] & 0xFFFFFFFF == 7
    assert on.bus.peek(_reads_c3()) == 5


def _reads_c3() -> int:
    """C3's address in READS."""
    from emulator.asm import assemble
    res = assemble(READS.format(passes=0), "<reads>")
    return res.image.symbols["c3"].value


def _pairs_machine(on: bool, pairs: int, access: str = "ldi @c1, r0", waits: int = 2,
                   second: str = "addi r0, r1"):
    """`pairs` times an external read (or write: `access`) then `second` (registers only by
    default), straight, then IDLE: code and data in external memory with `waits` wait states
    (C2 holds an address in RAM1)."""
    body = f"        {access}\n        {second}\n" * pairs
    cpu, bus, sym = _bare_program(f"        .text\n        .word start\nstart:  nop\n{body}"
                                  f"        idle\nc1:     .word 5\nc2:     .word 0x809c10\n",
                                  "<pairs>", True, waits)
    cpu.after_read = on
    return cpu


#: (access, wait states, a pair's cycles in a long run and their causes, the two as stepped
#: after the first pair, the instructions a pair more the loop places) by hand.  SPRU031 9: one
#: access on the external bus at a time; a read holds it 1 + w cycles, a write 2 + w, the
#: write's last cycle overlapping the next instruction (posted_write_tail).
#: - a read, w = 2: its fetch 1 + 2, D, the read 1 + 2 (R), E: 5 cycles, 1 base, 4 wait; the
#:   next instruction's fetch waits for the read's last cycle, then 1 + 2, D, R, E: 5 cycles, 1
#:   base, 2 wait, 2 memory.  The pair: 10, where two steady instructions take 6;
#: - a write, w = 2: its fetch 1 + 2, D, R, E with the write's first bus cycle, then 2 + 1 more
#:   on the bus, the last posted: 5 cycles, 1 base, 4 wait; the next fetch (3 cycles) does not
#:   fit the 2 free ones before the write and waits for its end, then D, R, E: 7 cycles, 1
#:   base, 2 wait, 4 memory;
#: - a read, w = 1: 3 cycles (1 base, 2 wait), then the next fetch after the read: 4 (1 base,
#:   1 wait, 2 memory);
#: - a write, w = 1: the next fetch (2 cycles) fits the 2 free ones before the write: 1 cycle;
#:   the pipeline is not steady after it (the bus is taken on), so the next write's fetch waits
#:   for the bus: 6 cycles (1 base, 2 wait, 3 memory), and so on.  Only the first write is
#:   placed by the loop (then the shape is lost), and not the instruction after it;
#: - an AR read, then used for an internal read: as a read then registers (the AR is ready
#:   at the read's end + 1, the next D comes 3 cycles later: no register stall);
#: - a read after a read, w = 2: its fetch waits for the first read's last cycle (1 + 2),
#:   D, its own read 1 + 2, E: 7 cycles (1 base, 4 wait, 2 memory); every read after the
#:   first is such a one, placed by the loop;
#: - a write, then a read: the read waits for the write's 4 bus cycles: fetch 3, D, read 3,
#:   E: 9 (1 base, 4 wait, 4 memory); the next write waits for that read: 7 (1 base, 4 wait,
#:   2 memory); after the first pair neither is in a shape the loop places.
PAIRS = [("ldi @c1, r0", 2, 10, {"base": 2, "wait": 6, "memory": 2},
          [(5, {"base": 1, "wait": 4}), (5, {"base": 1, "wait": 2, "memory": 2})], 1),
         ("ldi @c2, ar0|ldi *ar0, r6", 2, 10, {"base": 2, "wait": 6, "memory": 2},
          [(5, {"base": 1, "wait": 4}), (5, {"base": 1, "wait": 2, "memory": 2})], 1),
         ("ldi @c1, r0|ldi @c1, r1", 2, 14, {"base": 2, "wait": 8, "memory": 4},
          [(7, {"base": 1, "wait": 4, "memory": 2}), (7, {"base": 1, "wait": 4, "memory": 2})],
          2),
         ("sti r0, @c1|ldi @c1, r1", 2, 16, {"base": 2, "wait": 8, "memory": 6},
          [(7, {"base": 1, "wait": 4, "memory": 2}), (9, {"base": 1, "wait": 4, "memory": 4})],
          0),
         ("sti r0, @c1", 2, 12, {"base": 2, "wait": 6, "memory": 4},
          [(5, {"base": 1, "wait": 4}), (7, {"base": 1, "wait": 2, "memory": 4})], 2),
         ("ldi @c1, r0", 1, 7, {"base": 2, "wait": 3, "memory": 2},
          [(3, {"base": 1, "wait": 2}), (4, {"base": 1, "wait": 1, "memory": 2})], 1),
         ("sti r0, @c1", 1, 7, {"base": 2, "wait": 2, "memory": 3},
          [(6, {"base": 1, "wait": 2, "memory": 3}), (1, {"base": 1})], 0)]


@pytest.mark.parametrize("access,waits,cycles,causes,stepped,placed", PAIRS)
def test_after_read_pair_cycles_by_hand(access, waits, cycles, causes, stepped, placed):
    """A pair more costs the hand count, with AFTER_READ (the loop places what it may) and
    without (the model), and the runs end alike both ways; stepped (the model alone, _step) a
    pair after the first reads the same, one by one."""
    access, second = (access.split("|") + ["addi r0, r1"])[:2]
    runs = {}
    for on in (True, False):
        per = []
        for pairs in (3, 4):
            cpu = _pairs_machine(on, pairs, access, waits, second)
            assert cpu.run(100_000) == "idle"
            per.append((cpu.cycles, dict(cpu.timing.totals), cpu.after_read_placed))
        (c3, t3, n3), (c4, t4, n4) = per
        assert c4 - c3 == cycles
        assert {k: t4[k] - t3[k] for k in t4 if t4[k] != t3[k]} == causes
        assert n4 - n3 == (placed if on else 0)
        runs[on] = [p[:2] for p in per]
    assert runs[True] == runs[False]
    cpu = _pairs_machine(True, 3, access, waits, second)
    for _ in range(3):
        cpu.step()                      # NOP and the first pair
    pair = []
    for _ in range(2):
        before = cpu.cycles
        cpu.step()
        pair.append((cpu.cycles - before, cpu.last_causes))
    assert pair == stepped


# -- traces (TRACES): guarded exits and self-modifying code ------------------------------------
GUARDS = """
        .text
        .word start
start:  ldi 40, ar1
loop:   addi 1, r0
        tstb 1, r0
        beq even                ; taken every other pass: the trace's guard exits both ways
        addi 10, r1
        br join
even:   addi 100, r2
        sti r5, *ar5            ; a store into the trace's own code (patch: ADDI 1000, R4)
join:   addi 1, r6
patch:  addi 7, r4
        db ar1, loop
done:   idle
        br done
new:    addi 1000, r4
"""


def _guards(on: bool, timing: bool = True):
    cpu, bus, sym = _bare_program(GUARDS, "<traces>", timing, 1)
    cpu.traces = on
    cpu.set_reg("ar5", sym["patch"])
    # R5: the word stored over `patch` at every even pass, `new`'s (ADDI 1000, R4)
    cpu.set_reg("r5", bus.peek(sym["new"]))
    cpu.enable_budget_log()
    return cpu, sym


@pytest.mark.parametrize("timing", [True, False])
def test_trace_guards_exit_both_ways_and_follow_stored_code(timing):
    """A branch that goes one way and then the other inside traces, and a store into a later
    instruction of the same trace: the same registers, cycles, model state and profile with
    traces and without, and the hand values: 41 passes (DB from AR1 = 40), 21 odd R0 (R1 +=
    10 each), 20 even (R2 += 100 each); R4: ADDI 7 at the first pass, then the stored ADDI
    1000 (the first even pass stores it before it runs) 40 times."""
    ends = []
    for on in (True, False):
        cpu, sym = _guards(on, timing)
        reason = cpu.run(100_000)
        ends.append((reason, _state(cpu), _model_state(cpu) if timing else None,
                     _profile_items(cpu), cpu))
    assert ends[0][:4] == ends[1][:4]
    cpu = ends[0][4]
    assert ends[0][0] == "idle"
    m = 0xFFFFFFFF
    assert cpu.r[0] & m == 41 and cpu.r[1] & m == 210 and cpu.r[2] & m == 2000
    assert cpu.r[6] & m == 41 and cpu.r[4] & m == 7 + 40 * 1000
    assert cpu.block_instructions > 0 and cpu.trace_guard_exits > 0


def test_untimed_traces_same_both_ways():
    """Traces in the untimed loop: the firmware on the board (0.4 s in 20 ms steps), PROGRAM run
    whole and in runs of 5 cycles, and GUARDS: the same with traces and without."""
    on = _untimed_board_both_ways("traces")
    assert on.cpu.block_instructions > 0.3 * on.cpu.instructions
    for chunk in (None, 5):
        on, r_on, s_on = _program(True, False, 0, chunk, "traces")
        off, r_off, s_off = _program(False, False, 0, chunk, "traces")
        _same_program_ends(on, off, r_on, r_off, s_on, s_off)
        assert on.block_instructions > 0
