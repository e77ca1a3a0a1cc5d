"""Snapshots of the whole board in the debugger (emulator/snapshot.py, the compiled machine's
save_state/load_state): a state put back and run forward again gives what the first run gave
(the serial bytes and their times the PC decoded, the cycles, the machine's hash), on both
cores; their memory stays within the session's budget; and bad states are refused.

The expected values are the same machine's straight run, not the snapshot code: a restore that
missed any state (a device's, a host end's, the compass's random numbers, the event queue) would
make the second run differ from the first."""
import pytest

from emulator import ccore

from frontend import debug
from frontend.debug import DebugError, Session
from emulator.snapshot import restore, take
from tests.speed import needs_fast_core

ROBOT = "traces/standard/robot.csv.gz"
CORES = ["python"] + (["c"] if ccore.extension() is not None else [])


def _uart_bytes(s: Session, uart: str):
    st = s.board.serial(uart)
    return list(st.values), list(st.times)


# The Python core runs at about half of real time: its spans are a tenth of the C core's.
@pytest.mark.parametrize("core, at, later", [("python", 0.08, 0.16), ("c", 1.0, 2.0)])
def test_a_restored_board_runs_on_as_it_ran(core, at, later):
    if core not in CORES:
        pytest.skip("the compiled core is not built here")
    s = Session(trace=ROBOT, core=core)
    s.run_to(seconds=at)
    s.stepi(7)                                     # mid-tick, not at a run's boundary
    snap = s.state()
    cycle, instr, ticks = s.cpu.cycles, s.cpu.instructions, s.ticks
    s.run_to(seconds=later)
    first = (s.state_hash(), _uart_bytes(s, "uart1"), s.cpu.cycles, s.cpu.instructions,
             s.ticks, len(s.board.ctx.violations))
    assert first[1][0], "the board sent nothing: the test would prove nothing"
    s.restore(snap)
    assert (s.cpu.cycles, s.cpu.instructions, s.ticks) == (cycle, instr, ticks)
    assert len(_uart_bytes(s, "uart1")[0]) < len(first[1][0])
    s.run_to(seconds=later)
    again = (s.state_hash(), _uart_bytes(s, "uart1"), s.cpu.cycles, s.cpu.instructions,
             s.ticks, len(s.board.ctx.violations))
    assert again == first
    s.restore(snap)                                # a snapshot can be put back again
    assert s.cpu.cycles == cycle


@needs_fast_core
def test_the_compass_words_after_a_restore_are_the_same():
    s = Session(trace=ROBOT)                       # the board file's compass is on
    s.run_to(seconds=1.5)
    snap = s.state()
    s.run_to(seconds=3.0)
    fused = s.evaluate("[cmp_seen]")
    want = s.board.received_stream("uart2", 3.0)
    s.restore(snap)
    s.run_to(seconds=3.0)
    got = s.board.received_stream("uart2", 3.0)
    assert len(want.values) > 100                  # words arrived between 1.5 and 3 s
    assert list(got.values) == list(want.values) and list(got.times) == list(want.times)
    assert s.evaluate("[cmp_seen]") == fused


@needs_fast_core
def test_snapshots_stay_within_their_budget_and_going_back_still_lands_right():
    s = Session(trace=ROBOT, snapshot_mb=0.4)
    s.run_to(seconds=12.0)
    info = s.snapshot_info()
    assert info["bytes"] <= info["budget"] == 400_000
    assert info["dropped"] > 0 and info["oldest_cycle"] == 0     # reset's stays
    s.goto(seconds=2.5)
    back = s.state_hash()
    fresh = Session(trace=ROBOT)
    fresh.run_to(seconds=2.5)
    assert back == fresh.state_hash()


def test_a_snapshot_of_another_session_is_refused():
    a, b = Session(trace=ROBOT), Session(trace=ROBOT)
    with pytest.raises(DebugError, match="not a snapshot of this session"):
        b.restore(a.state())
    with pytest.raises(DebugError, match="not a snapshot"):
        b.restore("state")
    with pytest.raises(DebugError, match="snapshot-memory"):
        Session(trace=ROBOT, snapshot_mb=0)


def test_checkpoint_and_restart_in_batch_mode(tmp_path, capsys):
    script = tmp_path / "cmds.txt"
    script.write_text("run-to 0.05\ncheckpoint\nhash\nrun-to 0.1\ninfo checkpoints\n"
                      "restart 1\nhash\nrestart 2\ndelete checkpoint 1\nrestart 1\n"
                      "info snapshots\n")
    assert debug.main(["--trace", ROBOT, "-x", str(script), "--batch"]) == 0
    lines = capsys.readouterr().out.splitlines()
    hashes = [ln for ln in lines if len(ln) == 64 and set(ln) <= set("0123456789abcdef")]
    assert len(hashes) == 2 and hashes[0] == hashes[1]
    # 0.05 s of H1 cycles (CLKIN / 2 = 16.667 MHz): 833,333.3, the first cycle at or after it
    assert any(ln.startswith("checkpoint 1: cycle 833,334") for ln in lines)
    assert any(ln.startswith("1 cycle 833,334 instruction") for ln in lines)
    assert any(ln.startswith("restart at 0x") for ln in lines)
    assert "error: no checkpoint 2 (info checkpoints lists them)" in lines
    assert "error: no checkpoint 1 (info checkpoints lists them)" in lines
    assert any(" snapshots, " in ln and "of a budget of 256,000,000" in ln for ln in lines)
    assert debug.main(["--trace", ROBOT, "--snapshot-memory", "lots", "--batch"]) == 2
    assert "--snapshot-memory: 'lots' is not a positive number of MB" in capsys.readouterr().err


def test_the_scheduler_puts_its_pending_events_back():
    """The Python scheduler (emulator/sched.py) with callbacks: the events pending at the
    snapshot fire again, in the same order, after a restore; those made later are gone."""
    from emulator.sched import Scheduler
    q = Scheduler(1000.0)
    fired: list = []
    q.at(5, fired.append, "a")
    q.at(9, fired.append, "b")
    q.at(7, fired.append, "c")
    snap = take(q, fired)
    q.run_due(8)
    q.at(20, fired.append, "late")
    q.run_due(30)
    assert fired == ["a", "c", "b", "late"]
    restore(snap)
    assert fired == []
    q.run_due(30)
    assert fired == ["a", "c", "b"]


@pytest.mark.skipif(ccore.extension() is None, reason="the compiled core is not built here")
def test_the_compiled_machine_refuses_bad_states(tmp_path):
    from emulator.asm import main as asm_main
    dot = tmp_path / "dot.out"
    assert asm_main(["examples/dot.asm", "-o", str(dot)]) == 0
    s = Session(trace=ROBOT, core="c")
    m = s.cpu.m
    blob = m.save_state()
    with pytest.raises(ValueError, match="machine state: not a machine state"):
        m.load_state(b"\0" * 64)
    with pytest.raises(ValueError, match="machine state: truncated"):
        m.load_state(blob[:len(blob) // 2])
    with pytest.raises(ValueError, match="machine state: trailing bytes"):
        m.load_state(blob + b"\0")
    with pytest.raises(ValueError, match="hash's form"):
        m.load_state(m.save_state(False, True))
    bare = Session(bare=str(dot), core="c")
    with pytest.raises(ValueError, match="another build or board"):
        bare.cpu.m.load_state(blob)
    m.load_state(blob)                             # and the good one still goes in
    assert m.save_state() == blob

