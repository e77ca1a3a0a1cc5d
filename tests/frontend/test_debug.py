"""The debugger (frontend/debug.py) through its API and in --batch mode, on the paper's board with
the project's firmware and on the bare machine.

Expected values by hand from the firmware's source and TI's rules: an interrupt clears GIE
(SPRU031 3.1.7) and pushes the PC of the instruction it interrupted (main's IDLE + 1: the
firmware's main loop is ANDN, LDI, BNZ, IDLE); the stack starts at RAM block 1 (PUSH
pre-increments: SP = 0x809C01 after one push); IE = TINT0 | INT0 | INT2 (the firmware's start);
derive's first call is recip(100.0) = 0.01.  The converter's word is the board's own converter
state (the device, not the firmware)."""
import io
import math

import pytest

from frontend import debug
from frontend.debug import Cli, DebugError, Session
from peripherals.board import Board
from tests.firmware import fwharness as h

ROBOT = "traces/standard/robot.csv.gz"


@pytest.fixture
def s():
    return Session(trace=ROBOT)


def test_break_at_the_timer_isr(s):
    n = s.break_at("isr_tick")
    stop = s.cont()
    assert stop.reason == "breakpoint" and stop.pc == s.symbol("isr_tick")
    assert s.breakpoints[n].hits == 1
    assert s.reg("st") & 0x2000 == 0                         # GIE cleared by the entry
    assert s.reg("sp") == 0x809C01
    assert s.mem(0x809C01)[0] == s.symbol("main") + 4        # after main's IDLE
    assert s.reg("ie") == (1 << 8) | (1 << 0) | (1 << 2)
    # the timer's first interrupt, 10 ms after the timer started: 166,666 cycles (+ start-up)
    assert 166_666 < stop.cycle < 2 * 166_666
    again = s.cont()                                         # the next tick, 166,666 later
    assert again.pc == stop.pc and again.cycle - stop.cycle == pytest.approx(166_666, abs=200)


def test_watch_the_converter_stops_at_the_firmwares_read(s):
    s.watch("adc.data", "read")
    stop = s.cont()
    assert stop.reason == "watchpoint"
    # stopped after the read: the next instruction is the AND with the 12-bit mask
    assert s.label_of(stop.pc) == "it_rd+1"
    code = s.devices()["adc"]["word"]                        # the device's own last word
    assert s.reg("r0") & 0xFFFFFFFF == code
    assert f"read 0x{code:08X}" in stop.detail


def test_finish_out_of_a_math_routine(s):
    s.break_at("_recip")
    s.cont()                                                 # derive: recip(TICK_HZ)
    sp = s.reg("sp")
    ret = s.mem(sp)[0]
    stop = s.finish()
    assert stop.reason == "finish" and stop.pc == ret and s.reg("sp") == sp - 1
    assert s.evaluate("f(r0)") == pytest.approx(0.01, rel=1e-7)


def test_next_steps_over_a_call(s):
    s.break_at("derive")
    s.cont()
    # walk to the first CALL in derive, then next over it
    for _ in range(20):
        if s._decoded(s.cpu.pc).form.name == "call":
            break
        s.stepi()
    pc, sp = s.cpu.pc, s.reg("sp")
    stop = s.next()
    assert stop.pc == pc + 1 and s.reg("sp") == sp


def test_conditional_and_temporary_breakpoints_and_run_to(s):
    s.break_at("isr_tick", "[tickno] == 3")
    stop = s.cont()
    assert s.evaluate("[tickno]") == 3 and stop.reason == "breakpoint"
    s.delete()
    s.break_at("frame", temporary=True)
    stop = s.cont()
    assert stop.reason == "breakpoint" and not s.breakpoints
    stop = s.run_to(seconds=0.5)
    assert stop.reason == "time" and stop.cycle >= s.sched.cycles(0.5)
    stop = s.run_to(tick=60)
    assert stop.reason == "tick" and stop.pc == s.symbol("isr_tick")
    assert s.evaluate("[tickno]") in (59, 60)                # the previous tick is done


def test_debugging_does_not_change_what_the_firmware_sees():
    a = Board(trace=ROBOT)
    a.load(h.image())
    ra = a.run(1.2)
    s = Session(trace=ROBOT)
    s.break_at("isr_tick", "[tickno] % 7 == 0")
    s.break_at("cfuse")
    s.watch("uart1.data")
    stops = 0
    while True:
        stop = s.run_to(seconds=1.2)
        if stop.reason in ("time", "end"):
            break
        stops += 1
        if stops % 5 == 0:
            s.stepi(3)
    assert stops > 20
    rb = s.board.result(1.2)
    assert ra.serial["uart1"].data() == rb.serial["uart1"].data()
    assert list(ra.serial["uart1"].times) == list(rb.serial["uart1"].times)
    assert a.cpu.cycles == s.cpu.cycles and a.cpu.instructions == s.cpu.instructions


def test_the_same_steps_give_the_same_state():
    hashes = []
    for _ in range(2):
        s = Session(trace=ROBOT)
        s.run_to(seconds=0.6)
        s.stepi(1000)
        hashes.append(s.state_hash())
    assert hashes[0] == hashes[1]
    s.stepi(1)
    assert s.state_hash() != hashes[0]


def test_set_and_print(s):
    s.set("r3", 2.5)
    assert s.evaluate("f(r3)") == 2.5
    s.set("ar2", 0x1234)
    assert s.evaluate("ar2 + 1") == 0x1235
    s.set("[0x809900]", 7)
    assert s.evaluate("[0x809900] * 3") == 21
    s.set("k_dt", 0.25)                                      # a label: its word, as a float
    assert s.evaluate("f([k_dt])") == 0.25


@pytest.mark.parametrize("line, message", [
    ("frobnicate", "unknown command 'frobnicate'"),
    ("break nowhere", "unknown name 'nowhere'"),
    ("watch uart1.bogus", "device uart1 has no register 'bogus'"),
    ("watch dma.control", "no device register 'dma.control'"),
    ("print 1 + (2 *", "syntax error at column"),
    ("print r0 + nosuch", "unknown name 'nosuch' (not a register or a symbol) at column 6"),
    ("info nothing", "info nothing"),
    ("x/3q 0", "formats w"),
    ("set r0", "set REG"),
    ("delete 99", "no breakpoint or watchpoint number 99"),
])
def test_bad_input_gives_one_line_and_the_prompt(s, line, message):
    out = io.StringIO()
    assert Cli(s, out).run_line(line) is True
    text = out.getvalue()
    assert text.count("\n") == 1 and message in text, text


def test_batch_mode_script(tmp_path, capsys):
    script = tmp_path / "cmds.txt"
    script.write_text("break isr_tick\ncontinue\nprint pc == isr_tick\ninfo registers\n"
                      "x/2w codes\ninfo devices\nbacktrace\ncycles\nquit\nprint 1\n")
    assert debug.main(["--trace", ROBOT, "-x", str(script), "--batch"]) == 0
    out = capsys.readouterr().out
    assert "breakpoint 1 at 0x" in out and "<isr_tick>" in out
    assert "1 (0x1)" in out                                   # pc == isr_tick
    assert "IE 0x00000105  [INT0 INT2 TINT0]" in out
    assert "adc: " in out and "uart1: " in out and "interrupts: " in out
    assert out.rstrip().endswith("instructions") or "cycles" in out
    assert debug.main(["--trace", ROBOT, "-x", str(tmp_path / "none.txt"), "--batch"]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_bare_program(tmp_path):
    from emulator.asm import main as asm_main
    img = tmp_path / "dot.out"
    assert asm_main(["examples/dot.asm", "-o", str(img)]) == 0
    s = Session(bare=str(img))
    s.break_at("last")
    sums = []
    for _ in range(4):
        assert s.cont().reason == "breakpoint"
        sums.append(s.evaluate("f(r2)"))
    assert sums == [0.0, 0.5, 1.0, -2.0]                     # before each add: 0, .5, .5+.5, 1-3
    stop = s.cont()
    assert stop.reason == "idle"
    assert s.evaluate("f([result])") == 6.0                  # 0.5 + 0.5 - 3 + 8
    assert math.isfinite(s.cycles()["seconds"])


def test_errors_of_the_session_itself():
    with pytest.raises(DebugError, match="nope.csv"):
        Session(trace="nope.csv")


def test_cycles_of_the_last_command_and_of_the_tick(s):
    s.break_at("isr_tick")
    first = s.cont()
    second = s.cont()
    c = s.cycles()
    assert c["since_stop_cycles"] == second.cycle - first.cycle
    assert c["ticks"] == 2 and c["in_tick_cycles"] == 0
    s.stepi(5)
    assert s.cycles()["in_tick_cycles"] == s.cpu.cycles - second.cycle > 0


def test_reverse_stepi_1000_then_forward_1000_is_the_same_state(s):
    s.run_to(seconds=0.3)
    s.stepi(50)
    here, ticks, instr = s.state_hash(), s.ticks, s.cpu.instructions
    back = s.reverse_stepi(1000)
    assert s.cpu.instructions == instr - 1000 and back.reason == "step"
    assert s.state_hash() != here
    s.stepi(1000)
    assert s.cpu.instructions == instr
    assert s.state_hash() == here and s.ticks == ticks


def test_reverse_continue_and_goto(s):
    s.break_at("isr_tick")
    first = s.cont()
    second = s.cont()
    assert second.cycle > first.cycle
    back = s.reverse_continue()
    assert back.cycle == first.cycle and back.pc == s.symbol("isr_tick")
    assert s.ticks == 1
    again = s.cont()
    assert again.cycle == second.cycle                       # forward again: the same stop
    s.delete()
    s.goto(seconds=0.3)
    at = s.state_hash()
    s.goto(seconds=0.1)                                      # back in time
    assert s.cpu.cycles == s.sched.cycles(0.1)
    s.goto(seconds=0.3)
    assert s.state_hash() == at
    with pytest.raises(DebugError, match="reverse-continue: no breakpoint"):
        Session(trace=ROBOT).reverse_continue()


def test_reverse_commands_in_batch_mode(tmp_path, capsys):
    script = tmp_path / "r.txt"
    script.write_text("run-to 0.2\nstepi 10\nhash\nreverse-stepi 10\nstepi 10\nhash\n")
    assert debug.main(["--trace", ROBOT, "-x", str(script), "--batch"]) == 0
    hashes = [ln for ln in capsys.readouterr().out.splitlines() if len(ln) == 64]
    assert len(hashes) == 2 and hashes[0] == hashes[1]


def test_backtrace_shows_the_interrupt_entry_and_finish_leaves_the_routine(s):
    # a compass byte (uart2 RxRDY on INT2, the board file's [interrupts]) while main sleeps
    s.break_at("isr_rx2")
    s.cont()
    bt = s.backtrace()
    # the entry pushed main's PC after its IDLE onto the empty stack (SP was 0x809C00)
    assert bt[1] == (f"#1  0x{s.symbol('main') + 4:06X} in main+4 (interrupted by INT2; "
                     f"return address at 0x809C01)")
    assert len(bt) == 2
    s.stepi(3)                                   # the routine's pushes: the top is not the PC
    assert s.backtrace()[1] == bt[1]
    stop = s.finish()                            # back to the code it interrupted
    assert stop.pc == s.symbol("main") + 4 and s.reg("sp") == 0x809C00
    assert s.frames() == []
    assert s.backtrace() == [f"#0  0x{stop.pc:06X} in main+4"]


def test_backtrace_of_calls_inside_the_tick():
    s = Session(trace=ROBOT)
    s.run_to(tick=450)
    s.break_at("_recip")                         # the compass band check divides (cband)
    s.cont()
    fr = s.frames()
    assert [names for _, _, names in fr] == [None] * len(fr) and len(fr) >= 2
    # each return address follows a CALL, and the outermost one is main's call of its tick
    assert s.label_of(fr[-1][1]).startswith("m_tick")
    assert [slot for slot, _, _ in fr] == sorted((slot for slot, _, _ in fr), reverse=True)
    with pytest.raises(DebugError, match="no frame"):
        Session(trace=ROBOT).finish()            # at reset: nothing to return to


def test_the_enhanced_estimator_under_the_debugger():
    s = Session(trace=ROBOT, estimator="enhanced")
    s.break_at("est")                            # its routine exists in that image only
    stop = s.cont()
    assert stop.reason == "breakpoint" and s.label_of(stop.pc) == "est"
    with pytest.raises(DebugError, match="est"):
        Session(trace=ROBOT).break_at("est")     # the paper's image has no such label
