"""The Python core's shortcuts against its one-instruction-at-a-time reference: the timed loop's
steady path (emulator/cpu.py CPU._timed; TimingModel.steady_path) against the timing model's full
placement (TimingModel.cost), the RPTS NOP batch (CPU._rpts_nops; CPU.rpts_nop_batch) against
one `_step` per repeat, and the hot loops going on after a call for attention (CPU._resume;
CPU.resume_after_attention) against ending and starting again.  The same programs run with the shortcuts on and off must give every
instruction the same start cycle (so the same cycles; the batched NOP repeats call no handler and
are left out of that comparison), the same registers, memory, profile and model totals.  The
expected values are the reference's, which tests/emulator/test_timing*.py and test_cpu*.py check
against TI's rules; the shortcuts must also actually be taken."""
import pytest

from emulator import bench
from emulator.bus import RAM0_START, RAM1_START
from tests.emulator.boardruns import assert_same_end, firmware_board, run_in_steps


def _record_starts(cpu, log):
    """Wrap every compiled handler so that it logs (pc, the cycle its instruction starts): every
    run path sets sched.now to that cycle before it calls the handler."""
    orig = cpu._compile
    sched = cpu.sched

    def compile_(pc):
        entry = orig(pc)
        h = entry[0]

        def logged():
            log.append((pc, sched.now))
            return h()
        wrapped = (logged,) + tuple(entry[1:])
        if cpu.code.get(pc) is entry:
            cpu.code[pc] = wrapped
        return wrapped
    cpu._compile = compile_


def _not_nop_repeats(cpu, log):
    """The log without the instructions at NOP words (RPTS's batched repeats call no handler)."""
    return [e for e in log if not _is_plain_nop(cpu.bus.peek(e[0]))]


def _is_plain_nop(word):
    from emulator.asm.operands import Indirect
    from emulator.decode import decode
    d = decode(word, 0)
    return d.form is not None and d.form.sem == "nop" and not isinstance(d.raw.get("src"), Indirect)


def _shortcuts(cpu, on: bool) -> None:
    if cpu.timing is not None:
        cpu.timing.steady_path = on
    cpu.rpts_nop_batch = on
    cpu.resume_after_attention = on
    cpu.events_in_loop = on
    cpu.slots_in_loop = on
    cpu.run_profile = on
    cpu.quiet_lines = on


def _board(steady: bool, seconds: float, timing: bool = True):
    board = firmware_board("python", timing)
    _shortcuts(board.cpu, steady)
    log = []
    _record_starts(board.cpu, log)
    steps = run_in_steps(board, seconds, 0.01,             # 10 ms steps, as the budget meter's
                         lambda cpu: (list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions))
    return board, log, steps


@pytest.mark.parametrize("timing,seconds", [(True, 1.5), (False, 1.0)])
def test_firmware_on_the_board_same_cycles_with_and_without_the_shortcuts(timing, seconds):
    on, log_on, steps_on = _board(True, seconds, timing)
    off, log_off, steps_off = _board(False, seconds, timing)
    if timing:
        m_on, m_off = on.cpu.timing, off.cpu.timing
        assert m_off.steady_instructions == 0
        # the path carried most of the firmware (fetches from the EPROM, internal data)
        assert m_on.steady_instructions > 0.6 * on.cpu.instructions
        assert m_on.totals == m_off.totals
        assert m_on.instructions == m_off.instructions
    assert len(log_on) < len(log_off)                      # the NOP repeats were batched
    log_on, log_off = _not_nop_repeats(on.cpu, log_on), _not_nop_repeats(off.cpu, log_off)
    assert len(log_on) == len(log_off) > 100_000
    first = next((i for i, (a, b) in enumerate(zip(log_on, log_off)) if a != b), None)
    assert first is None, f"instruction {first}: {log_on[first]} != {log_off[first]}"
    assert steps_on == steps_off
    assert_same_end(on, off, seconds)


def _count_calls(cpu, name):
    """Count the calls of cpu.<name> (a method run() calls through the instance) in a list of
    one."""
    calls = [0]
    method = getattr(cpu, name)

    def counted():
        calls[0] += 1
        return method()
    setattr(cpu, name, counted)
    return calls


def _run_all(cpu, chunk):
    """cpu.run to its halt, whole (chunk None) or `chunk` cycles at a time."""
    if chunk is None:
        return cpu.run(100_000)
    for _ in range(100_000):
        reason = cpu.run(chunk)
        if reason is not None:
            return reason
    return None


def _kernel(kind, waits, steady, n=300):
    cpu = bench.kernel(kind, n, True, waits, "python")
    _shortcuts(cpu, steady)
    log = []
    _record_starts(cpu, log)
    reason = cpu.run(2_000_000)
    return cpu, log, reason


@pytest.mark.parametrize("kind", ["int", "float"])
@pytest.mark.parametrize("waits", [0, 1, 2, 5])
def test_bench_kernels_same_cycles_with_and_without_the_steady_path(kind, waits):
    on, log_on, r_on = _kernel(kind, waits, True)
    off, log_off, r_off = _kernel(kind, waits, False)
    assert r_on == r_off
    assert log_on == log_off and len(log_on) > 1000
    assert (list(on.r), on.pc, on.cycles, on.instructions) == \
        (list(off.r), off.pc, off.cycles, off.instructions)
    assert on.timing.totals == off.timing.totals
    assert off.timing.steady_instructions == 0
    if waits:                        # the kernels run from external memory: the path is taken
        assert on.timing.steady_instructions > 0


RPTS_PROGRAM = """
        .text
start:  ldi 0, r0
        ldi 3, r1
loop:   rpts 40
        nop
        addi 1, r0
        rpts 0
        nop
        rpts 2
        nop *ar0++
        rpts 5
        nop r3
        sti r0, *ar2
        rpts 7
        nop
        subi 1, r1
        bnz loop
        idle
"""


@pytest.mark.parametrize("timing,waits", [(False, 0), (True, 0), (True, 2)])
@pytest.mark.parametrize("chunk", [None, 7])
def test_rpts_nop_batch_same_as_one_step_each(timing, waits, chunk):
    """RPTS n NOP (also n = 0, NOP with an operand, a run stopped every few cycles: a batch ends
    at the run's limit) with and without the batch.  Whole, the batch runs every repeat of a
    plain NOP, the first (timed: with its fetch) and the last (the repeat's end) included:
    `_step` runs only the three NOP *AR0++ a pass (an operand: not plain)."""
    out = []
    steps = []
    for batch in (True, False):
        cpu = bench._machine(RPTS_PROGRAM, timing, waits, "python")
        _shortcuts(cpu, batch)
        cpu.set_reg("ar0", RAM0_START)
        cpu.set_reg("ar2", RAM1_START)
        cpu.enable_budget_log()
        log = []
        _record_starts(cpu, log)
        steps.append(_count_calls(cpu, "_step"))
        reason = _run_all(cpu, chunk)
        out.append((reason, list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions,
                    cpu.take_profile(), _not_nop_repeats(cpu, log),
                    cpu.timing.totals if timing else None, cpu.bus.peek(RAM1_START)))
    assert out[0] == out[1]
    reason, r, pc, cycles, instructions, profile = out[0][:6]
    assert reason == "idle"
    assert r[0] & 0xFFFFFFFF == 3 and cpu.bus.peek(RAM1_START) == 3
    # hand count: 2 + 3 passes of 68 (RPTS n runs its instruction n + 1 times: 41 + 1 + 3 +
    # 6 + 8 repeats, 5 RPTS, ADDI, STI, SUBI, BNZ) + IDLE
    assert instructions == 2 + 3 * 68 + 1
    if chunk is None:
        assert steps[0][0] == 3 * 3 and steps[1][0] == 3 * 59


DELAY_PROGRAM = """
        .text
        .space 64               ; (the vectors)
start:  ldi 0, r0
        ldi 0, r2
        ldi 0, r7
        ldi 5, r4
outer:  ldi 30, ar1
loop:   addi 1, r0
        dbd ar1, loop
        addi 2, r2
        sti r2, *ar2
        nop
        brd next
        ldi 3, r3
        addi r3, r0
        subi 1, r0
next:   subi 1, r4
        bnzd outer
        nop
        nop
        nop
        ldi 0, ie
        idle
isr:    addi 1, r7
        reti
"""


@pytest.mark.parametrize("timing,waits", [(False, 0), (True, 0), (True, 2)])
@pytest.mark.parametrize("chunk", [None, 7])
def test_delay_slots_and_events_in_the_loop_same_as_run(timing, waits, chunk):
    """Delayed branches (DBD, BRD, BcondD: their slots a store, loads and ALU operations) while
    timer 0 interrupts every few dozen cycles, the whole run or a run stopped every few cycles
    (ends inside the slots): the loops' own slots (untimed CPU._slots, timed the loop's paths
    counted down) and the untimed loop's events (CPU.events_in_loop) against `_step` and run()
    for each; timed also from external memory (the steady path's shape)."""
    from emulator.asm import assemble
    from emulator.onchip import T_CLKSRC, T_GO, T_HLD, TIMER_BASES
    isr = assemble(DELAY_PROGRAM, "<t>").image.symbols["isr"].value
    out = []
    steps = []
    for on, events in ((True, True), (False, False), (True, False)):
        cpu = bench._machine(DELAY_PROGRAM, timing, waits, "python")
        _shortcuts(cpu, on)
        cpu.events_in_loop = events
        cpu.set_reg("ar2", RAM1_START)
        cpu.enable_budget_log()                             # (the profile kept)
        cpu.bus.poke(9, isr)                                # TINT0's vector
        cpu.set_reg("ie", 0x100)                            # ETINT0
        cpu.set_reg("st", cpu.reg("st") | 0x2000)           # GIE
        cpu.bus.write(TIMER_BASES[0] + 8, 23)
        cpu.bus.write(TIMER_BASES[0], T_GO | T_HLD | T_CLKSRC)
        n_steps = _count_calls(cpu, "_step")
        fired = _count_calls(cpu, "_fire_due")
        log = []
        _record_starts(cpu, log)
        reason = _run_all(cpu, chunk)
        runs = len(cpu._runs)
        out.append((reason, list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions,
                    cpu.take_profile(), log, cpu.timing.totals if timing else None,
                    cpu.bus.peek(RAM1_START)))
        steps.append((n_steps[0], fired[0], runs))
    assert out[0] == out[1] == out[2]
    reason, r = out[0][:2]
    assert reason == "idle"
    # hand count: 5 passes of +31 (the DB loop, AR1 = 30 down to -1) + 3 - 1 in R0, +2 x 31 in
    # R2 (stored by the slot's STI), R4 counted down to 0; the timer interrupted some passes
    assert (r[0], r[2], r[4]) == (165, 310, 0)
    assert r[7] > 3
    if chunk is None or not waits:
        # the slots ran in the loop (runs of 7 cycles from external memory hold two
        # instructions: a run rarely reaches the slots)
        assert steps[0][0] < steps[1][0] / 2
    if not timing:
        assert steps[0][1] < steps[2][1]            # and events fired there (run() fired fewer)
        assert steps[0][2] and not steps[1][2]      # the profile was kept by runs
    assert out[0][5]                                # (a profile kept, the same on every path)


SELF_PATCH = """
        .text
        .space 64
start:  ldi 3, r1
        ldi 0, r0
loop:   nop
        addi 1, r0
        sti r2, *ar0
        subi 1, r1
        bnz loop
        idle
patch:  br loop + 1
"""


@pytest.mark.parametrize("runs", [True, False])
def test_profile_by_runs_when_the_code_changes_under_it(runs):
    """A straight-line run that overwrites its own first instruction: NOP (1 cycle) becomes
    BR to the next address (4 cycles, SPRU031 13 BR), so the same run, counted by runs
    (RUN_PROFILE), costs more after the first pass: its cycles are the code's as compiled when
    it ran.  Hand count over 3 passes: 1 + 4 + 4 at `loop`, 3 at each other instruction of
    the loop (BNZ: 4 each, taken twice and not once: 12)."""
    from emulator.asm import assemble
    sym = assemble(SELF_PATCH, "<t>").image.symbols
    cpu = bench._machine(SELF_PATCH, False, 0, "python")
    cpu.run_profile = runs
    cpu.enable_budget_log()
    cpu.set_reg("ar0", sym["loop"].value)                 # where the STI writes
    cpu.set_reg("r2", cpu.bus.peek(sym["patch"].value))   # what: the BR word
    assert cpu.run(10_000) == "idle"
    prof = cpu.take_profile()
    loop = sym["loop"].value
    assert cpu.reg("r0") & 0xFFFFFFFF == 3
    assert prof[loop] == 1 + 4 + 4
    assert [prof[loop + k] for k in (1, 2, 3)] == [3, 3, 3]
    assert prof[loop + 4] == 12
    assert sum(prof.values()) == cpu.cycles


def _delay_machine(runs: bool):
    """DELAY_PROGRAM untimed, its profile kept by runs or per instruction, no timer."""
    cpu = bench._machine(DELAY_PROGRAM, False, 0, "python")
    cpu.run_profile = runs
    cpu.set_reg("ar2", RAM1_START)
    cpu.enable_budget_log()
    return cpu


def test_profile_by_runs_with_a_small_code_cache_and_few_runs_pending(monkeypatch):
    """The delayed-branch program with the code cache emptied every 6 compiles (CODE_CACHE_ENTRIES)
    and the counted runs folded whenever more than 2 wait (RUNS_PENDING): the same profile and
    end as one dict update per instruction."""
    from emulator import cpu as cpu_mod
    monkeypatch.setattr(cpu_mod, "CODE_CACHE_ENTRIES", 6)
    monkeypatch.setattr(cpu_mod, "RUNS_PENDING", 2)
    ends = []
    for runs in (True, False):
        cpu = _delay_machine(runs)
        folds = _count_calls(cpu, "_fold_runs") if runs else [0]
        reason = _run_all(cpu, 5)
        assert len(cpu.code) <= 6
        ends.append((reason, list(cpu.r), cpu.cycles, cpu.instructions, cpu.take_profile()))
        if runs:
            assert folds[0] > 10                        # folded often
    assert ends[0] == ends[1]
    assert ends[0][0] == "idle" and sum(ends[0][4].values()) == ends[0][2]


def test_counted_runs_are_folded_when_many_wait(monkeypatch):
    """RUNS_PENDING bounds what waits: with 0, run() folds the runs between its loops, beyond
    the folds before each compile, and the profile is the per-instruction one."""
    from emulator import cpu as cpu_mod
    monkeypatch.setattr(cpu_mod, "RUNS_PENDING", 0)
    ends = []
    for runs in (True, False):
        cpu = _delay_machine(runs)
        folds = _count_calls(cpu, "_fold_runs")
        compiles = [0]
        compile_ = cpu._compile

        def counted(pc):
            compiles[0] += 1
            return compile_(pc)
        cpu._compile = counted
        reason = _run_all(cpu, 5)
        ends.append((reason, list(cpu.r), cpu.cycles, cpu.instructions, cpu.take_profile()))
        if runs:
            assert folds[0] > compiles[0] + 10
    assert ends[0] == ends[1]
