"""The Python core's handler tidying (emulator/cpu.py `_tidy`, TIDY_HANDLERS): each instruction's
generated source made smaller before it is compiled must do exactly what the source as generated
does.  The reference is the untidied handler (the generator's output, which the CPU tests check
against TI's rules); the comparison covers every form of the instruction table, stepped one at a
time with every memory access recorded, and random streams run whole by the hot loops with and
without a timing model.  The shapes the tidying must and must not touch are checked by hand."""
import random

import pytest

from emulator import cpu as cpu_mod
from emulator import isa
from emulator.decode import decode
from tests.emulator.test_ccore_lockstep import CODE, random_word, state, stream_both_ways, \
    stream_machine


def _source(word):
    return cpu_mod._generate(decode(word, CODE))


def _body(src):
    return [ln.strip() for ln in src.splitlines()[1:]]


def test_cmpi_keeps_only_its_flags():
    """CMPI 255, R0 (SPRU031 13: the result is not loaded into any register): the difference and
    its OVM saturation are dropped; the flags and the next PC stay."""
    word = 0x04E000FF
    assert decode(word, CODE).mnemonic == "cmpi"
    raw, tidy = _body(_source(word)), _body(cpu_mod._tidy(_source(word)))
    assert any(ln.startswith("res") for ln in raw) and any("r[21] & 0x80" in ln for ln in raw)
    assert not any(ln.startswith("res") for ln in tidy)
    assert not any("r[21] & 0x80" in ln for ln in tidy)
    assert any(ln.startswith("r[21] = ") for ln in tidy) and tidy[-1] == f"return {CODE + 1}"


def test_status_updates_latch_only_what_the_flag_word_can_hold():
    """The generator's status update (_Gen.set_flags) latches V into LV and UF into LUF only
    when the flag word can hold them: LDI *+AR7(32), R0 sets N and Z and clears V and UF (no
    latch, the word as it is); CMPI's word holds C, V, Z, N (V latched, no UF latch); ADDF's
    comes from the float unit (both latched).  The copies between LDI's loaded word and its
    result are gone once tidied."""
    def st(word):
        lines = [ln for ln in _body(_source(word)) if ln.startswith("r[21] = ")]
        assert len(lines) == 1
        return lines[0]
    ldi = st(0x08400720)
    assert ldi.startswith("r[21] = r[21] & 0xffffffe1 | nf") and "<<" not in ldi
    cmpi = st(0x04E000FF)
    assert "& 2) << 4" in cmpi and "& 16) << 2" not in cmpi
    addf = st(0x01E1F000)
    assert decode(0x01E1F000, CODE).mnemonic == "addf"
    assert "& 2) << 4" in addf and "& 16) << 2" in addf
    assert len(_body(cpu_mod._tidy(_source(0x08400720)))) < len(_body(_source(0x08400720)))


def test_a_dead_value_that_calls_stays():
    """A temporary nobody reads is dropped only when computing it calls nothing (a call may read
    a device or change state)."""
    assert cpu_mod._drop_dead(["x1 = rd(a1, 5)", "return 6"]) == ["x1 = rd(a1, 5)", "return 6"]
    assert cpu_mod._drop_dead(["x1 = a1 + 1", "return 6"]) == ["return 6"]
    body = ["x1 = a1 & 3", "if v and r[21] & 0x80:", "    x1 = 7", "return 6"]
    assert cpu_mod._drop_dead(body) == ["return 6"]
    called = ["x1 = a1 & 3", "if chk(v):", "    x1 = 7", "return 6"]
    assert cpu_mod._drop_dead(called) == called
    read = ["x1 = a1 & 3", "if v:", "    x1 = 7", "r[0] = x1", "return 6"]
    assert cpu_mod._drop_dead(read) == read


def test_simplify_propagates_only_single_assignments():
    assert cpu_mod._simplify(["x1 = 0x5", "y2 = x1", "r[0] = y2 + x1", "return 3"]) == \
        ["r[0] = 0x5 + 0x5", "return 3"]
    twice = ["x1 = 0x5", "if v:", "    x1 = 0x6", "r[0] = x1", "return 3"]
    assert cpu_mod._simplify(twice) == twice
    # a copy of a temporary written twice is not a copy of one value
    body = ["y2 = x1", "r[0] = y2", "return 3"]
    assert cpu_mod._simplify(["x1 = r[1]", "x1 = r[2]"] + body) == \
        ["x1 = r[1]", "x1 = r[2]"] + body


def _machine(word, n, tidy, log):
    bus, sched, cpu = stream_machine([word, 0x0C800000, 0x0C800000, 0x0C800000], n, 0, "python")
    cpu.tidy_handlers = tidy
    cpu.observe(lambda ev, *info: log.append((ev,) + info[:2]) if ev in ("read", "write")
                else None)
    return cpu


def test_every_form_steps_the_same_tidied_or_not():
    rng = random.Random(0x7D1)
    forms = 0
    for form in isa.FORMS:
        words = [w for w in (random_word(rng, form) for _ in range(5)) if w is not None]
        forms += bool(words)
        for k, word in enumerate(words):
            ends = []
            for tidy in (True, False):
                log = []
                cpu = _machine(word, k, tidy, log)
                reason = cpu.step()
                ends.append((reason, state(cpu), log, cpu.violations, cpu.last_halt))
            assert ends[0] == ends[1], f"{form.name} {word:08x}"
    assert forms > 0.95 * len(isa.FORMS)


@pytest.mark.parametrize("timing", [0, 1, 2])
def test_random_streams_run_the_same_tidied_or_not(timing):
    rng = random.Random(0x7D2 + timing)

    def switch(cpu, on):
        cpu.tidy_handlers = on

    def ends(bus, cpu, reason):
        return (reason, state(cpu), cpu.last_halt, cpu.violations,
                cpu.timing.totals if cpu.timing else None,
                [bus.peek(0x809800 + k) for k in range(0, 0x800, 7)])
    for n in range(60):
        tidied, plain = stream_both_ways(rng, n, timing, switch, 600, ends)
        assert tidied == plain, n
