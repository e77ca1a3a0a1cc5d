"""The board devices' numbers the compiled core's devices.c uses, generated from the Python
modules that define them (the 8251A's status and command bits, the serial line's levels and
history bound, the multiplexer's exponential cut-off, the codes peripherals/cboard.py shares
with C), so none is written twice.

    python -m peripherals.cgen            # rewrites emulator/_ccore/gen_devices.h
    python -m peripherals.cgen --check    # exit 1 if the checked-in file is stale

(emulator.cgen writes the chip's gen_ops.h and gen_consts.h the same way; this one lives here so
that the chip's generator never imports the board.)
"""
from __future__ import annotations

import sys

from emulator import cgen

from . import cboard

OUT = cgen.OUT.with_name("gen_devices.h")

CONSTANTS = (
    ("ST_TXRDY", "peripherals.usart8251", "ST_TXRDY"),
    ("ST_RXRDY", "peripherals.usart8251", "ST_RXRDY"),
    ("ST_TXEMPTY", "peripherals.usart8251", "ST_TXEMPTY"),
    ("ST_PE", "peripherals.usart8251", "ST_PE"),
    ("ST_OE", "peripherals.usart8251", "ST_OE"),
    ("ST_FE", "peripherals.usart8251", "ST_FE"),
    ("ST_SYNDET", "peripherals.usart8251", "ST_SYNDET"),
    ("ST_DSR", "peripherals.usart8251", "ST_DSR"),
    ("CMD_TXEN", "peripherals.usart8251", "CMD_TXEN"),
    ("CMD_RXE", "peripherals.usart8251", "CMD_RXE"),
    ("CMD_SBRK", "peripherals.usart8251", "CMD_SBRK"),
    ("CMD_ER", "peripherals.usart8251", "CMD_ER"),
    ("CMD_IR", "peripherals.usart8251", "CMD_IR"),
    ("MARK", "peripherals.serialline", "MARK"),
    ("SPACE", "peripherals.serialline", "SPACE"),
    ("LINE_HISTORY_STEPS", "peripherals.serialline", "LINE_HISTORY_STEPS"),
    ("RC_UNDERFLOW", "peripherals.adg506", "RC_UNDERFLOW"),
)


def generated_files() -> dict:
    consts = cgen.read_constants(CONSTANTS) + [(n, v, "peripherals.cboard")
                                               for n, v in cboard.c_codes()]
    return {OUT: cgen.constants_header(consts, "`python -m peripherals.cgen`",
                                       "C31_GEN_DEVICES_H")}


def main(argv: list[str]) -> int:
    return cgen.write_or_check(generated_files(), argv, "peripherals.cgen")


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
