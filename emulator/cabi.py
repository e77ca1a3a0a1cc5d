"""The codes the compiled core (emulator/_ccore) and its Python side (emulator/ccore.py) exchange,
written once here; `python -m emulator.cgen` writes them into _ccore/gen_consts.h.

  RK_*   memory region kinds the Python Bus's regions are given to C as
  OPF_*  predecoded instruction flags (the predecoder sets them, the run loop reads them)
  RP_*   report kinds C hands back (violations, warnings); board devices' from RP_DEVICE on
         (peripherals/cboard.py DEVICE_REPORTS)
  LG_*   entries of the CPU's record the budget meter reads
  C_*    the timing causes, in emulator.timing.ALL_CAUSES order (the totals C returns)
"""
from __future__ import annotations

from .timing import ALL_CAUSES

RK_PLAIN, RK_ONCHIP, RK_DEVICE = 0, 1, 2
OPF_FORBIDDEN_IN_SLOT, OPF_FLUSH, OPF_IDLE, OPF_ILLEGAL = 1, 2, 4, 8
OPF_NOP = 16        # NOP with a register operand (or none): does nothing but take its cycles
OPF_COND_FLUSH = 32  # a flushing instruction with a condition (it flushes untaken only by a setting)
RP_SLOT = 1         # forbidden instruction in a delay slot: a = word
RP_INTERLOCK = 2    # LDFI/LDII/SIGI waits for XF1: a = kind (isa.INTERLOCK_KINDS' index)
RP_SERIAL = 3       # serial port 0 enabled
RP_ROM_WRITE = 4    # a = address, b = value, c = region index
RP_UNMAPPED = 5     # a = address, b = 0 read / 1 write (policy warn)
RP_DEVICE = 32      # board devices' reports from here
LG_INTERRUPT, LG_IDLE = 1, 2
#: reports C holds before the run returns to hand them over (then goes on where it stopped), so a
#: firmware that violates on every access costs bounded memory (our choice)
REPORTS_FLUSH = 4096
#: pages of predecoded instructions kept (about 110 KB each; a firmware uses a few): code on more
#: pages than this is decoded each time it runs instead (random bytes run as code would
#: otherwise cost up to 1.8 GB; our choice)
DECODED_PAGES_KEPT = 512

#: C names of the causes, index = position in the totals
CAUSE_NAMES = tuple("C_" + c.upper() for c in ALL_CAUSES)


def c_constants() -> list[tuple[str, int]]:
    """(C name, value) of every code above."""
    out = [(n, globals()[n]) for n in (
        "RK_PLAIN", "RK_ONCHIP", "RK_DEVICE", "OPF_FORBIDDEN_IN_SLOT", "OPF_FLUSH", "OPF_IDLE",
        "OPF_ILLEGAL", "OPF_NOP", "OPF_COND_FLUSH", "RP_SLOT", "RP_INTERLOCK", "RP_SERIAL",
        "RP_ROM_WRITE", "RP_UNMAPPED", "RP_DEVICE", "LG_INTERRUPT", "LG_IDLE", "REPORTS_FLUSH", "DECODED_PAGES_KEPT")]
    out += [(name, i) for i, name in enumerate(CAUSE_NAMES)]
    out.append(("NCAUSES", len(CAUSE_NAMES)))
    return out
