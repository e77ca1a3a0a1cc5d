"""Shared fixtures of the front-end tests: the stand-in firmware (tests/frontend/programs/
standin.asm) assembled once, a good and a broken variant."""
from pathlib import Path

import pytest

from emulator.asm import assemble
from emulator.imagefile import write_coff

PROGRAMS = Path(__file__).with_name("programs")
#: the stand-in's placement: vectors and code in the board's EPROM, variables in its SRAM
SECTIONS = {"vectors": 0, ".text": 0x40, ".bss": 0x10000}
#: RPTS count after the multiplexer write: 20 -> 21 NOPs = 1.26 us > the board file's slowest
#: settling (gyro inputs: 0.3 us + 72.5 ns x ln 8192 = 0.95 us); 0 = convert at once (broken)
GOOD_SETTLE, BROKEN_SETTLE = 20, 0
BAUDDIV = 16                       # 2.4576 MHz / 16 = 153.6 kHz = 16 x 9600 bd


def assembled(program: str, **defines):
    path = PROGRAMS / program
    res = assemble(path.read_text(), str(path), sections=SECTIONS, defines=defines)
    assert not res.errors, res.errors
    return res.image


@pytest.fixture(scope="session")
def standin(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("fw") / "standin.out"
    write_coff(assembled("standin.asm", SETTLE=GOOD_SETTLE, BAUDDIV=BAUDDIV), p)
    return p


@pytest.fixture(scope="session")
def broken(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("fw") / "broken.out"
    write_coff(assembled("standin.asm", SETTLE=BROKEN_SETTLE, BAUDDIV=BAUDDIV), p)
    return p
