"""The C31 memory bus: address regions -> storage or device handlers.

One 24-bit word address space (SPRU031 2.3: 16M 32-bit words).  A region is either plain memory
(RAM, or ROM when `writable=False`) or a device object with `read(addr) -> int` and
`write(addr, value)`.  Each region carries its wait states and a name for the timing model
(the timing model) and for violation/trace messages.

Speed (hot path): plain memory lives in 1024-word pages (Python lists).  `rpages[a >> 10]` /
`wpages[a >> 10]` hold the page list when the whole page belongs to one plain RAM (or, for reads,
ROM) region, else None.  The CPU's compiled instruction handlers index those tables inline, so an
ordinary memory access costs two list subscripts and never a Python call; everything else (devices,
ROM writes, partial pages, unmapped addresses, observed accesses) goes through `read()`/`write()`.

Writes through either path invalidate the CPU's decoded-instruction cache for that address
(`code_cache`, shared with the CPU).

Unmapped accesses follow `unmapped` (a named setting): "error" raises BusError, "warn" records a
warning once per 1K page (and reads 0 / ignores the write), "ignore" reads 0 silently.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass, field

ADDRESS_MASK = 0xFFFFFF                  # SPRU031 2.3: 24-bit word addresses
WORD_MASK = 0xFFFFFFFF
PAGE_BITS = 10
PAGE_WORDS = 1 << PAGE_BITS
PAGE_MASK = PAGE_WORDS - 1
NUM_PAGES = (ADDRESS_MASK + 1) >> PAGE_BITS

# C31 on-chip memory map (SPRU031 fig. 3-x, TMS320C31 data sheet memory map)
PERIPH_START, PERIPH_END = 0x808000, 0x8097FF     # peripheral bus (memory-mapped registers)
RAM0_START, RAM0_END = 0x809800, 0x809BFF         # internal RAM block 0 (1K words)
RAM1_START, RAM1_END = 0x809C00, 0x809FFF         # internal RAM block 1 (1K words)

#: addresses whose region read/write remember (a board's devices are a few dozen, and the
#: words the CPU reaches through read/write rather than its page tables - the interrupt
#: vectors, the stack under an interrupt - a few more; our choice)
REGION_ADDRESSES_KEPT = 4096
UNMAPPED_POLICIES = ("error", "warn", "ignore")
#: default policy for accesses that hit no region (named setting)
DEFAULT_UNMAPPED = "error"


class BusError(Exception):
    """An access the bus cannot serve (unmapped with policy "error", or a mapping mistake)."""

    def __init__(self, message: str, address: int | None = None, pc: int | None = None):
        self.address = address
        self.pc = pc
        super().__init__(message)


@dataclass
class Region:
    start: int
    end: int                       # inclusive
    name: str
    device: object = None          # None for plain memory
    writable: bool = True          # plain memory only: False = ROM
    wait_states: int = 0           # for the timing model
    external: bool = True          # on the external bus (timing model); chip regions say False
    lazy: bool = False             # plain memory whose pages are allocated on first write
    info: dict = field(default_factory=dict)   # free-form settings for the timing model

    @property
    def is_memory(self) -> bool:
        return self.device is None

    def contains(self, a: int) -> bool:
        return self.start <= a <= self.end


class CodeCache(dict):
    """The CPU's compiled instructions by address (a dict).  A dropped entry (a write to its word,
    `del`, `pop`, `clear`) is told to `on_drop(address or None for all)`: the Python core's
    superblocks are made of these entries and follow them.  Writers test `a in cache` first, so
    the hook costs nothing for a write to a word that holds no compiled instruction."""
    __slots__ = ("on_drop",)

    def __init__(self):
        super().__init__()
        self.on_drop = None

    def __delitem__(self, a):
        dict.__delitem__(self, a)
        if self.on_drop is not None:
            self.on_drop(a)

    def pop(self, a, *default):
        if a in self:
            v = dict.pop(self, a)
            if self.on_drop is not None:
                self.on_drop(a)
            return v
        return dict.pop(self, a, *default)

    def clear(self):
        dict.clear(self)
        if self.on_drop is not None:
            self.on_drop(None)


class Bus:
    """Regions, fast page tables and the slow access path."""
    #: not machine state (emulator/snapshot.py): the compiled instructions (dropped for a page
    #: whose words a restore changed), the debugger's observer, the fast page tables (made
    #: again from the pages and regions)
    _SNAPSHOT_SKIP = ("code_cache", "observer", "rpages", "wpages", "_region_at_address")

    def __init__(self, unmapped: str = DEFAULT_UNMAPPED):
        if unmapped not in UNMAPPED_POLICIES:
            raise ValueError(f"unmapped policy must be one of {UNMAPPED_POLICIES}, not {unmapped!r}")
        self.unmapped = unmapped
        self.regions: list[Region] = []
        self._starts: list[int] = []
        #: regions by the addresses read or written there (read/write: a dict lookup instead
        #: of region_at's search; emptied when a region is mapped or a snapshot is put back; at
        #: most REGION_ADDRESSES_KEPT)
        self._region_at_address: dict[int, Region] = {}
        self._pages: dict[int, list[int]] = {}        # page number -> storage (plain memory)
        self.rpages: list = [None] * NUM_PAGES        # hot path: readable whole pages
        self.wpages: list = [None] * NUM_PAGES        # hot path: writable whole pages
        #: address -> compiled handler (the CPU's; a CodeCache while it runs superblocks)
        self.code_cache: dict = {}
        self.warnings: list[str] = []
        self._warned_pages: set[int] = set()
        #: observer(kind, address, value, region) for every slow-path access; kind "r"/"w"
        self.observer = None
        #: called with (message) when a ROM write or unmapped access is reported (violations)
        self.on_report = None
        #: set by the CPU: returns the PC of the instruction being executed (for messages)
        self.pc_source = None
        #: the compiled core's memory (emulator.ccore.CCPU): when set, it holds the contents and
        #: every access below goes to it; regions mapped later are mapped there too
        self.backend = None

    # -- mapping ------------------------------------------------------------------------------
    def map(self, start: int, end: int, device_or_array=None, name: str = "", wait_states: int = 0,
            writable: bool = True, external: bool = True, lazy: bool = False, **info) -> Region:
        """Map [start, end] (inclusive word addresses).  `device_or_array` is None (zeroed RAM),
        a sequence of initial words (copied into the bus's storage; see peek/poke), or a device
        with read(addr)/write(addr, value)."""
        if not (0 <= start <= end <= ADDRESS_MASK):
            raise BusError(f"region {name!r}: bad range 0x{start:x}-0x{end:x}")
        for r in self.regions:
            if start <= r.end and r.start <= end:
                raise BusError(f"region {name!r} 0x{start:06x}-0x{end:06x} overlaps {r.name!r} "
                               f"0x{r.start:06x}-0x{r.end:06x}")
        device = None
        init = None
        if device_or_array is not None:
            if hasattr(device_or_array, "read") and hasattr(device_or_array, "write"):
                device = device_or_array
            else:
                init = list(device_or_array)
                if len(init) > end - start + 1:
                    raise BusError(f"region {name!r}: {len(init)} initial words do not fit")
        region = Region(start, end, name or f"0x{start:06x}", device, writable, wait_states,
                        external, lazy and device is None, dict(info))
        i = bisect.bisect_left(self._starts, start)
        self._starts.insert(i, start)
        self.regions.insert(i, region)
        self._region_at_address.clear()
        if self.backend is not None:
            self.backend.map_region(region)
            if init:
                for k, w in enumerate(init):
                    self.poke(start + k, w)
            return region
        if device is None:
            if not region.lazy:
                for p in range(start >> PAGE_BITS, (end >> PAGE_BITS) + 1):
                    self._page(p)
            self._refresh_pages(region)
            if init:
                for k, w in enumerate(init):
                    self.poke(start + k, w)
        return region

    def _snapshot_restored(self, changed: set[int]) -> None:
        """emulator/snapshot.py put words back: the compiled instructions of every page whose
        words changed (by the container's id), or that is gone, are compiled again."""
        self._region_at_address.clear()
        live = {p for p, page in self._pages.items() if id(page) not in changed}
        for a in [a for a in self.code_cache if (a >> PAGE_BITS) not in live]:
            del self.code_cache[a]
        if self.backend is None:
            self.rpages[:] = [None] * NUM_PAGES
            self.wpages[:] = [None] * NUM_PAGES
            for r in self.regions:
                if r.device is None:
                    self._refresh_pages(r)

    def _page(self, p: int) -> list[int]:
        page = self._pages.get(p)
        if page is None:
            page = self._pages[p] = [0] * PAGE_WORDS
        return page

    def _refresh_pages(self, region: Region, only: int | None = None) -> None:
        """Install fast-path entries for pages wholly inside `region` (and allocated); `only`:
        just that page (one allocated on first write: not every page of a 16M-word region)."""
        pages = range(region.start >> PAGE_BITS, (region.end >> PAGE_BITS) + 1) if only is None \
            else (only,)
        for p in pages:
            lo, hi = p << PAGE_BITS, (p << PAGE_BITS) + PAGE_MASK
            if lo < region.start or hi > region.end or p not in self._pages:
                continue
            self.rpages[p] = self._pages[p]
            if region.writable:
                self.wpages[p] = self._pages[p]

    def region_at(self, a: int) -> Region | None:
        i = bisect.bisect_right(self._starts, a) - 1
        if i >= 0:
            r = self.regions[i]
            if a <= r.end:
                return r
        return None

    # -- debugger / loader access (no side effects, no observers) --------------------------
    def peek(self, a: int) -> int:
        a &= ADDRESS_MASK
        if self.backend is not None:
            return self.backend.peek(a)
        r = self.region_at(a)
        if r is None:
            return 0
        if r.device is not None:
            peek = getattr(r.device, "peek", None)
            return peek(a) & WORD_MASK if peek else 0
        page = self._pages.get(a >> PAGE_BITS)
        return page[a & PAGE_MASK] if page is not None else 0

    def poke(self, a: int, value: int) -> None:
        """Store into plain memory (RAM or ROM) without a violation: for loaders."""
        a &= ADDRESS_MASK
        r = self.region_at(a)
        if r is None or r.device is not None:
            raise BusError(f"cannot load a word at 0x{a:06x}: " +
                           ("no memory region there" if r is None else f"{r.name} is a device"),
                           address=a)
        if self.backend is not None:
            self.backend.poke(a, value & WORD_MASK)
            return
        p = a >> PAGE_BITS
        fresh = p not in self._pages
        self._page(p)[a & PAGE_MASK] = value & WORD_MASK
        if fresh:
            self._refresh_pages(r, p)
        if a in self.code_cache:
            del self.code_cache[a]

    def load(self, address: int, words) -> None:
        """poke() of consecutive words from `address`, a region's run of them checked once."""
        n = len(words)
        k = 0
        while k < n:
            a = (address + k) & ADDRESS_MASK
            r = self.region_at(a)
            if r is None or r.device is not None or self.backend is None:
                self.poke(a, words[k])          # (its checks and messages; the pages' upkeep)
                k += 1
                continue
            run = min(n - k, r.end - a + 1)
            poke = self.backend.poke
            for j in range(run):
                poke(a + j, words[k + j] & WORD_MASK)
            k += run

    # -- slow path ------------------------------------------------------------------------------
    def _pc(self):
        return self.pc_source() if self.pc_source else None

    def _unmapped(self, kind: str, a: int) -> None:
        pc = self._pc()
        where = f" (PC 0x{pc:06x})" if pc is not None else ""
        msg = f"unmapped {kind} at 0x{a:06x}{where}"
        if self.unmapped == "error":
            raise BusError(msg, address=a, pc=pc)
        if self.unmapped == "warn" and (a >> PAGE_BITS) not in self._warned_pages:
            self._warned_pages.add(a >> PAGE_BITS)
            self.warnings.append(msg)
            if self.on_report:
                self.on_report(msg)

    def _region_of(self, a: int) -> Region | None:
        """region_at(a), remembered for the address (read and write)."""
        r = self.region_at(a)
        if r is not None and len(self._region_at_address) < REGION_ADDRESSES_KEPT:
            self._region_at_address[a] = r
        return r

    def read(self, a: int) -> int:
        a &= ADDRESS_MASK
        if self.backend is not None:
            return self.backend.bus_read(a)
        r = self._region_at_address.get(a)
        if r is None:
            r = self._region_of(a)
        if r is None:
            self._unmapped("read", a)
            v = 0
        elif r.device is not None:
            v = r.device.read(a) & WORD_MASK
        else:
            page = self._pages.get(a >> PAGE_BITS)
            v = page[a & PAGE_MASK] if page is not None else 0
        if self.observer is not None:
            self.observer("r", a, v, r)
        return v

    def write(self, a: int, value: int) -> None:
        a &= ADDRESS_MASK
        value &= WORD_MASK
        if self.backend is not None:
            self.backend.bus_write(a, value)
            return
        r = self._region_at_address.get(a)
        if r is None:
            r = self._region_of(a)
        if self.observer is not None:
            self.observer("w", a, value, r)
        if r is None:
            self._unmapped("write", a)
            return
        if r.device is not None:
            r.device.write(a, value)
            return
        if not r.writable:
            pc = self._pc()
            msg = f"write of 0x{value:08x} to read-only {r.name} at 0x{a:06x}" + \
                  (f" (PC 0x{pc:06x})" if pc is not None else "")
            if self.on_report:
                self.on_report(msg)
            else:
                self.warnings.append(msg)
            return
        p = a >> PAGE_BITS
        fresh = p not in self._pages
        self._page(p)[a & PAGE_MASK] = value
        if fresh:
            self._refresh_pages(r, p)
        if a in self.code_cache:
            del self.code_cache[a]


def map_flat_ram(bus: Bus, name: str = "flat RAM", wait_states: int = 0,
                 external: bool = False) -> None:
    """Fill every address no region covers with lazily allocated RAM (the bare runner's 16M).
    By default it is ideal memory for the timing model (not on the external bus: zero wait,
    never contended); `external=True` puts it on the primary bus with `wait_states` (RDY)."""
    a = 0
    for r in list(bus.regions):
        if r.start > a:
            bus.map(a, r.start - 1, None, name, wait_states=wait_states, lazy=True,
                    external=external)
        a = r.end + 1
    if a <= ADDRESS_MASK:
        bus.map(a, ADDRESS_MASK, None, name, wait_states=wait_states, lazy=True,
                external=external)
