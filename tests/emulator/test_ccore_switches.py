"""The compiled core's fast paths against the general code each stands for, on the firmware's
board.  Each fast path has a switch (`Machine.set_flag(name, 0|1)`) and a count of how often it
was taken.  The firmware on the default board and trace, run in 10 ms steps with the switch on
and off, must give the same registers, PC, cycles and instructions after every step, the same
model totals, the same model state but for the paths' own counts, the same budget log, profile,
RAM and host bytes (tests/emulator/boardruns.py); with the switch off the path must not be taken,
with it on at least as often as the row says.  The general code each replaces is checked against
the Python core, the reference, in test_ccore_lockstep_programs.py's board run and, for the
devices, in tests/peripherals/.

The switches (the file and function where each lives):
  steady_block    cpu.c steady_run: the lean loop's instructions fetched from external memory,
                  the steady shape timed inline, instead of the lean loop's call per instruction
  steady_place    cpu.c steady_run: an instruction that leaves the steady shape (a device access
                  or one right after it) placed by timing_place_one without timing_cost's dispatch
  place_one       timing.c timing_place_one: an external fetch with at most one data access,
                  instead of timing_place_fx's general loops
  steady_ext      cpu.c steady_ext_place: a device access from the steady shape (the bus free
                  from its fetch on) placed without timing_place_one's slot searches
  jump_floor      timing.c timing_jump: a wake-up from IDLE clears the rings only from the cycle
                  the last jump went to (less 2), not from the window's start
  lazy_attention  cpu.c wreg, cpu_set_pin, reti, m_sched_at: the run loops stop only where
                  something can change for them: register writes to GIE, RM, the cache bits, new
                  IE/IF bits, RE and IOF (not the condition flags, RS, RC, an interrupt disabled
                  or cleared); not an interrupt pin going high, nor a RETI with nothing pending
                  and enabled; an event scheduled before every other lowers the loops' limit
  entry_place     timing.c timing_place_entry: an interrupt entry (the PC pushed to a free
                  internal slot, the vector read on a free external bus) placed without
                  timing_place's loops
  line_walk       devices.c rx_hunt, line_levels_at: a receiver on a serial line without a
                  break walks the data waveform alone (rx_hunt with one index; line_levels_at
                  with each step setting the samples from the first one at or after it) instead
                  of the general searches over both waveforms (line_find_at, line_level_at)
  host_check      devices.c host_catch_up: a host end's receiver queues no event for a character
                  (its start-bit check and its finish run in host_catch_up when due) instead of
                  a check event and a finish event
"""
from dataclasses import dataclass, field

import pytest

from emulator import ccore
from tests.emulator.boardruns import assert_same_runs, firmware_board, run_in_steps

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

#: emulated seconds of each run (the firmware calibrates for its first second; the serial
#: traffic, the converter and the compass run throughout)
SECONDS = 5.0


def _model_count(name):
    return lambda board: board.cpu.timing.state()[name]


def _device_count(name):
    return lambda board: board.cpu.m.board_device_state("switches", 0)[name]


def _host_bytes(board) -> int:
    return len(board.result(SECONDS).serial["uart1"])


@dataclass(frozen=True)
class Switch:
    flag: str
    taken: object                       # board -> how often the path was taken so far
    at_least: object                    # board (switched on, at the end) -> the least count
    #: the model state's entries that differ between the two runs (the paths' own counts);
    #: None: the state is not compared (the devices' paths leave the model alone)
    counters: tuple | None = field(default=())


SWITCHES = [
    Switch("steady_block", _model_count("steady_block_taken"),
           lambda b: 0.5 * b.cpu.instructions,              # the firmware's straight line
           ("steady_block_taken", "steady_place_taken")),   # its direct placement too
    Switch("steady_place", _model_count("steady_place_taken"),
           lambda b: 0.001 * b.cpu.instructions,            # device accesses and after them
           ("steady_place_taken",)),
    Switch("place_one", _model_count("place_one_taken"),
           lambda b: 0.05 * b.cpu.instructions,
           ("place_one_taken", "steady_place_taken")),
    Switch("steady_ext", lambda b: b.cpu.m.steady_ext_taken(),
           # the serial ports, the converter and the compass's port, from the straight line
           lambda b: 0.001 * b.cpu.instructions),
    Switch("jump_floor", _model_count("jump_floor_taken"),
           lambda b: 100 * SECONDS,            # it wakes from IDLE about 900 times a second
           ("jump_floor_taken",)),
    Switch("lazy_attention", _model_count("attention_skipped"),
           # about 1000 interrupts a second, each restoring RS and RC (and ST as it was)
           lambda b: 1000 * SECONDS,
           ("attention_skipped",)),
    Switch("entry_place", lambda b: b.cpu.m.entry_place_taken(),
           # the timer tick and the serial interrupts, nearly all placed directly
           lambda b: 1000 * SECONDS),
    Switch("line_walk", _device_count("line_walk_taken"), _host_bytes, None),
    Switch("host_check", _device_count("host_check_taken"), _host_bytes, None),
]


def _run(s: Switch, on: bool):
    """(board, the path's count when the switch was set, the state after each 10 ms step)"""
    board = firmware_board("c")
    board.cpu.m.set_flag(s.flag, int(on))
    at_start = s.taken(board)
    return board, at_start, run_in_steps(board, SECONDS, 0.01, lambda cpu: (
        list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions))


@pytest.mark.parametrize("s", SWITCHES, ids=lambda s: s.flag)
def test_firmware_on_the_board_same_with_and_without_the_fast_path(s):
    on, start_on, steps_on = _run(s, True)
    off, start_off, steps_off = _run(s, False)
    assert s.taken(off) == start_off
    assert s.taken(on) - start_on >= s.at_least(on) > 0
    counters = None if s.counters is None else dict.fromkeys(s.counters, 0)
    assert_same_runs(on, steps_on, off, steps_off, SECONDS, counters)


#: set_flag's names that are settings, not fast paths (no general code to compare with)
SETTINGS = {
    "logging", "profiling", "log_accesses",      # the budget log, the profile, the access log
    "xf_in0", "xf_in1", "idle",                  # pins and the CPU's state, set by Python
    "c_predecode", "c_predecode_dbcond",         # the decoder's source (test_ccore_cdecode.py)
}


def test_every_switch_of_the_compiled_core_is_in_the_table():
    """A flag added to set_flag (emulator/_ccore/module.c and devices.c board_set_flag) must be
    a row of SWITCHES or one of SETTINGS: a fast path is not added without its comparison."""
    import re
    from pathlib import Path
    src = Path(ccore.__file__).parent / "_ccore"
    names = set()
    for f in ("module.c", "devices.c"):
        names |= set(re.findall(r'!strcmp\(name, "(\w+)"\)', (src / f).read_text(encoding="utf-8")))
    assert {"steady_block", "line_walk", "logging"} <= names         # the pattern still reads them
    assert names - SETTINGS == {s.flag for s in SWITCHES}
