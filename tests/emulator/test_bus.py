"""Bus: regions, fast page tables, slow path, unmapped policies, ROM, code-cache invalidation."""
import pytest

from emulator.bus import (PAGE_WORDS, RAM0_START, Bus, BusError, map_flat_ram)
from emulator.run import build_bare


class Dev:
    def __init__(self):
        self.log = []

    def read(self, a):
        self.log.append(("r", a))
        return 0x1234

    def write(self, a, v):
        self.log.append(("w", a, v))


def test_fast_pages_only_for_whole_plain_pages():
    bus = Bus()
    bus.map(0x0, 0x3F3F, [1, 2, 3], "ROM", writable=False)
    bus.map(0x10000, 0x13FFE, None, "RAM")
    # ROM pages wholly inside are readable fast, never writable fast
    assert bus.rpages[0] is not None and bus.wpages[0] is None
    # the last partial ROM page (0x3C00-0x3FFF holds 0x3F40..) goes through the slow path
    assert bus.rpages[0x3F3F >> 10] is None
    # RAM 0x10000-0x13FFE: the last page is partial
    assert bus.wpages[0x10000 >> 10] is not None and bus.wpages[0x13FFE >> 10] is None
    assert bus.read(1) == 2
    bus.write(0x13FFE, 7)
    assert bus.read(0x13FFE) == 7


def test_overlap_rejected():
    bus = Bus()
    bus.map(0, 0xFF, None, "a")
    with pytest.raises(BusError, match="overlaps"):
        bus.map(0x80, 0x100, None, "b")


def test_rom_write_reported_not_stored():
    bus = Bus()
    reports = []
    bus.on_report = reports.append
    bus.map(0, 0x3F, [5], "vectors", writable=False)
    bus.write(0, 9)
    assert bus.read(0) == 5 and "read-only vectors" in reports[0]


@pytest.mark.parametrize("policy", ["error", "warn", "ignore"])
def test_unmapped_policy(policy):
    bus = Bus(unmapped=policy)
    if policy == "error":
        with pytest.raises(BusError, match="unmapped read at 0x400000"):
            bus.read(0x400000)
        return
    assert bus.read(0x400000) == 0
    bus.write(0x400001, 1)
    assert len(bus.warnings) == (1 if policy == "warn" else 0)   # once per page


def test_device_region_and_observer():
    bus = Bus()
    dev = Dev()
    bus.map(0x400000, 0x400001, dev, "uart")
    seen = []
    bus.observer = lambda *a: seen.append(a[:3])
    assert bus.read(0x400001) == 0x1234
    bus.write(0x400000, 0x4E)
    assert dev.log == [("r", 0x400001), ("w", 0x400000, 0x4E)]
    assert seen == [("r", 0x400001, 0x1234), ("w", 0x400000, 0x4E)]


def test_device_addresses_remembered_within_bound_and_forgotten_by_a_restore(monkeypatch):
    from emulator import bus as bus_mod
    from emulator import snapshot
    monkeypatch.setattr(bus_mod, "REGION_ADDRESSES_KEPT", 2)
    bus = Bus(unmapped="ignore")
    a, b = Dev(), Dev()
    bus.map(0x400000, 0x40000F, a, "a")
    before = snapshot.take(bus)             # (device b not mapped yet)
    bus.map(0x400010, 0x40001F, b, "b")
    assert bus.read(0x400011) == 0x1234     # remembered (b's region), then 0x400000
    for k in range(0x400000, 0x400020):     # more addresses than are remembered
        bus.write(k, k & 0xFF)
    assert [e[1] for e in a.log] == list(range(0x400000, 0x400010))
    assert [e[1] for e in b.log] == [0x400011] + list(range(0x400010, 0x400020))
    assert sorted(bus._region_at_address) == [0x400000, 0x400011]
    bus.read(0x400011)
    snapshot.restore(before)
    # b is not on the restored bus: the address is unmapped again, not b's
    assert bus.read(0x400011) == 0 and b.log[-1] == ("r", 0x400011)
    assert bus.read(0x400001) == 0x1234 and a.log[-1] == ("r", 0x400001)


def test_memory_addresses_remembered_too_and_forgotten_by_a_map():
    bus = Bus(unmapped="ignore")
    bus.map(0x1000, 0x13FF, None, "ram")
    bus.write(0x1234, 7)
    assert bus.read(0x1234) == 7 and bus.read(0x5000) == 0
    assert bus._region_at_address == {0x1234: bus.region_at(0x1234)}     # (not the unmapped one)
    bus.map(0x5000, 0x53FF, None, "more")
    assert bus._region_at_address == {}
    bus.write(0x5000, 9)
    assert bus.read(0x5000) == 9


def test_flat_ram_fills_gaps_lazily():
    bus, sched, cpu = build_bare(core="python")          # looks at the Python bus's pages
    r = bus.region_at(0x123456)
    assert r.lazy and bus.read(0x123456) == 0
    bus.write(0x123456, 42)
    assert bus.rpages[0x123456 >> 10] is not None and bus.read(0x123456) == 42
    # the chip's own regions stay
    assert bus.region_at(RAM0_START).name == "internal RAM0"
    assert bus.region_at(0x808020).name == "peripheral bus"


def test_write_invalidates_code_cache():
    bus = Bus()
    bus.map(0, PAGE_WORDS - 1, None, "ram")
    bus.code_cache[5] = "handler"
    bus.write(5, 1)
    assert 5 not in bus.code_cache
    bus.code_cache[6] = "handler"
    bus.poke(6, 1)
    assert 6 not in bus.code_cache


def test_cpu_device_access_sees_current_cycle():
    """sched.now is the cycle of the instruction doing the access (the board's devices rely on it)."""
    from emulator.asm import assemble
    from emulator.run import load_into
    bus = Bus()
    from emulator.sched import Scheduler
    from emulator.cpu import CPU
    sched = Scheduler(16e6)
    cpu = CPU(bus, sched)
    stamps = []

    class Stamp(Dev):
        def write(self, a, v):
            stamps.append((sched.now, cpu.pc_of_current_instruction, v))

    bus.map(0x400000, 0x400000, Stamp(), "port")
    map_flat_ram(bus)
    res = assemble("""
start:  ldi 3, r0
        ldi 40h, ar0
        lsh 16, ar0
        nop
        sti r0, *ar0
        idle
""")
    load_into(bus, res.image)
    cpu.pc = 0
    assert cpu.run(100) == "idle"
    assert stamps == [(4, 4, 3)]
