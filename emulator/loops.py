"""The Python core's hot loops, `CPU._fast` (no timing model) and `CPU._timed` (with one), built
from one template each with their repeated pieces written once.

Why a template: the loops run a few million instructions a second, and a function call in the
per-instruction path costs about 5 % of the Python core, so a piece of the loop (the RPTB block
end, telling the timing model the steady path's pending bus cycles, a superblock's or a trace's
result, ...) cannot be a helper function.  The instruction handlers show the way (cpu.py turns each
instruction into Python source and compiles it): here the loops' source is put together from the
templates below once, at import, and compiled in cpu.py's namespace, so the code that runs is what
a hand-inlined loop would be.  Helper functions remain where the call does not cost: off the
per-instruction path (`CPU._resume`, `CPU._block_end`, `CPU._blk_index`).

The templates are Python source in which a line `@name(key=value, ...)` stands for the piece
`name` (a function below returning source text) with those arguments, indented as that line;
pieces may use pieces.  A piece may end inside an open block (block_end's `if`): the template's
lines after it, indented one step deeper than the `@` line, go on in that block.  `$NAME` is one
of CONSTANTS (a register number or a mask of emulator.isa and emulator.bus, written as its value:
the compiler folds it as it folded the literals the loops had before).  The names the loops use
at run time are cpu.py's: they are compiled in its namespace.

Reading the result: `python -m emulator.loops [_fast|_timed]` prints the generated source; the
functions' code names it `<emulator.loops CPU._timed ...>` and the source is in `linecache`, so a
traceback through a loop shows its lines.
"""
from __future__ import annotations

import linecache
import re
import string
import sys
import textwrap

from .bus import ADDRESS_MASK, WORD_MASK
from .isa import REG_IF, REG_RC, REG_RE, REG_RS, REG_ST, ST_RM

#: RC's sign bit: RPTB repeats while RC, decremented at the block end, is not negative
#: (SPRU031 7.2: the block repeats RC + 1 times)
RC_SIGN = 0x80000000
#: the constants the templates name ($NAME), as they are written into the source
CONSTANTS = {"REG_ST": str(REG_ST), "REG_RS": str(REG_RS), "REG_RE": str(REG_RE),
             "REG_IF": str(REG_IF),
             "REG_RC": str(REG_RC), "ST_RM": hex(ST_RM), "ADDRESS_MASK": hex(ADDRESS_MASK),
             "WORD_MASK": hex(WORD_MASK), "RC_SIGN": hex(RC_SIGN),
             # the timed loop's lz when no bus cycles are pending (LAZY_STEADY): below every
             # cycle (a run's first fetch starts at cycle -2)
             "NOT_PENDING": str(-(1 << 40))}

_PIECES = {}


def _piece(f):
    _PIECES[f.__name__] = f
    return f


def _fill(template: str, **kw) -> str:
    """`template` (dedented) with {key} replaced by kw[key]; a line that is only `{key}` takes
    that value's lines at its indentation (none for an empty value)."""
    out = []
    for line in textwrap.dedent(template).strip("\n").split("\n"):
        s = line.strip()
        if s.startswith("{") and s.endswith("}") and s[1:-1] in kw:
            value = kw[s[1:-1]]
            indent = line[:len(line) - len(line.lstrip())]
            out.extend(indent + v if v.strip() else "" for v in value.split("\n") if value)
        else:
            for k, v in kw.items():
                line = line.replace("{" + k + "}", v)
            out.append(line)
    return "\n".join(out)


# ----------------------------------------------------------------------------------------------
# pieces of both loops
# ----------------------------------------------------------------------------------------------
@_piece
def enter() -> str:
    """The locals every loop starts with (the loop's limit in _lim[0], 0 on a call for
    attention)."""
    return _fill("""
        r = self.r
        hc = self.code
        lim = self._lim
        lim[0] = limit
        sched = self.sched
        compile_ = self._compile
        """)


@_piece
def tables(owner: str) -> str:
    """The superblock/trace table locals; traces add to the profile dict they were built with,
    so a new one (take_profile) empties the table (`owner`: the attribute that remembers it)."""
    return _fill("""
        block_at = self._block_at
        brl = self._brl
        if tracing and prof is not None and prof is not self.{owner}:
            # traces add to the profile dict they were built with (take_profile made a new one)
            self.{owner} = prof
            blocks.clear()
        """, owner=owner)


@_piece
def profile() -> str:
    """The profile: cycles by address (dict.get: a bytecode fewer than adding in place under a
    KeyError guard, and as fast)."""
    return _fill("""
        if prof is not None:
            prof[pc] = prof.get(pc, 0) + c
        """)


#: the block end's test with the live registers: a repeat (RPTB, or RPTS, which repeats a block
#: of one: RS = RE) is on, the instruction at pc is its last and it did not branch
LIVE_END = "r[$REG_ST] & $ST_RM and pc == r[$REG_RE] & $ADDRESS_MASK and npc == pc + 1"


@_piece
def rptb_count(back: bool = False, done: str = "re_ = re1 = -5") -> str:
    """The repeat's end (SPRU031 7.2): RC counts down; while it stays >= 0 the block goes back to
    RS, else the repeat mode (ST.RM) ends and `done` runs (the hot loops: no block end to look
    for); `back`: note the jump back in a local."""
    return _fill("""
        rc = (r[$REG_RC] - 1) & $WORD_MASK
        r[$REG_RC] = rc
        if rc < $RC_SIGN:
            npc = r[$REG_RS] & $ADDRESS_MASK
            {back}
        else:
            r[$REG_ST] &= ~$ST_RM
            {done}
        """, back="back = True" if back else "", done=done)


@_piece
def resume(also: str = "", timed: bool = False) -> str:
    """After a call for attention (lim[0] == 0): go on here when run() would come straight back
    (CPU._resume), with RE and RM as they are now; `also`: another local to take the limit.
    `timed` (SLOTS_IN_LOOP): it may go on with a delayed branch's slots pending (CPU._resume's
    `slots`, the repeat mode off, the first slot's instruction fit for one); then dl, the slots
    the loop counts down (`slot_countdown`), is set from CPU._delay when the branch that set it
    has just run - in the steady path's own loop (also lim0: which then ends, lim0 = 0, and the
    slots run in the outer path, which counts them) or in the outer path (dnew: its count-down
    passes this instruction, the branch itself).  A first slot whose instruction may not be in
    one ends the loop: `_step` reports it."""
    take = also + " = " if also else ""
    return _fill("""
        limit = lim[0] = {take}self._resume(limit, cyc{slots})
        {pending}
        re_, re1 = self._block_end()
        """, take=take, slots=", slots_here" if timed else "", pending=_fill("""
            if limit and self._delay and not dl:
                # a delayed branch has just run: its slots run here, counted down
                if self._slot_fits(npc):
                    dl = self._delay
                    {new}
                else:
                    limit = lim[0] = {take}0
            """, take=take, new="lim0 = 0" if also == "lim0" else "dnew = True") if timed else "")


@_piece
def slot_countdown() -> str:
    """SLOTS_IN_LOOP: after an instruction of the outer path (its block end done, as `_step`
    does before its slot count), one slot fewer (unless it is the delayed branch, dnew); after
    the last, the branch's target (None: not taken).  Before another slot, `_step`'s test of
    the instruction (one a slot may not hold, or the repeat mode on: the loop ends and `_step`
    runs it) and what run() does between two slots: no interrupt is taken in them, and its
    INTn latch (`_check_interrupts`), as CPU._slots does.  (The latch finds nothing to set in
    the tests: a pin change that would give it a bit calls for attention, whose `resume`
    latches, and an IF write keeps the bits of low pins, CPU._wreg.)"""
    return _fill("""
        if dl:
            if dnew:
                dnew = False
            else:
                dl -= 1
                self._delay = dl
                if not dl:
                    if self._delay_target is not None:
                        npc = self._delay_target
                        self._delay_target = None
                elif r[$REG_ST] & $ST_RM or not self._slot_fits(npc):
                    pc = npc
                    break
                elif INT_PIN_MODE == "level":
                    r[$REG_IF] |= ~self.pins & 0xF
        """)


@_piece
def block_end(next_known: bool = False, back: bool = False, also: str = "",
              timed: bool = False) -> str:
    """The block end after an instruction at pc (next PC npc): RE and RM as at the loop's start
    (re_, re1: RE and RE + 1, -5 when no block repeat is on) unless the instruction called for
    attention, when it may have written ST/RS/RE/RC: then the live registers decide, as in _step.
    `next_known`: npc is known to be pc + 1 here; `back`: note a jump back (rptb_count);
    `also`: as resume's."""
    return _fill("""
        if {test} or not lim[0]:
            # the block end (RE and RM as at the loop's start); when this instruction
            # called for attention it may have written ST/RS/RE/RC: then the live
            # registers decide
            {back}
            if lim[0] or {live}:
                @rptb_count(back={back_arg})
            if not lim[0]:
                # a call for attention: go on here when run() would come straight back
                {resume}
        """, test="pc == re_" if next_known else "npc == re1 and pc == re_",
                 resume=f"@resume(also={also!r}, timed={timed!r})",
                 live=LIVE_END.replace(" and npc == pc + 1", "") if next_known else LIVE_END,
                 back="back = False" if back else "", back_arg=repr(back))


@_piece
def fire_due(runs: bool = False) -> str:
    """The loop's limit was an event's cycle (not the run's end, not a call for attention): fire
    what is due as run() would (CPU._fire_due, the CPU's state left as the loop's end leaves it)
    and go on when run() would start the loop again at once (CPU._resume), else end.  `runs`:
    with the profile by runs the run so far is counted here (and taken off n, which gets it
    again where the run ends)."""
    return _fill("""
        self.pc = pc
        self.cycles = cyc
        self.instructions += {so_far}
        n = {left}
        self.pc_of_current_instruction = pc
        sched.run_due(cyc)
        sched.now = cyc
        limit = lim[0] = self._resume(end, cyc)
        if not limit:
            break
        re_, re1 = self._block_end()
        """, so_far="n + pc - bs" if runs else "n", left="bs - pc" if runs else "0")


@_piece
def leave(count: str) -> str:
    """What every loop leaves in the CPU (`count`: the instructions it ran)."""
    return _fill("""
        self.pc = pc
        self.cycles = cyc
        self.instructions += {count}
        self.pc_of_current_instruction = pc
        """, count=count)


# ----------------------------------------------------------------------------------------------
# pieces of _fast
# ----------------------------------------------------------------------------------------------
@_piece
def run_count(last: str, first: str) -> str:
    """The profile by runs (RUN_PROFILE): the straight-line run from bs to `last` is counted
    once more (CPU._runs: first address -> {last address: count}) and its instructions added to
    n, the next one starts at `first`."""
    return _fill("""
        e_ = runs.get(bs)
        if e_ is None:
            e_ = runs[bs] = {}
        e_[{last}] = e_.get({last}, 0) + 1
        n += {last} - bs + 1
        bs = {first}
        """, last=last, first=first)


@_piece
def step_runs() -> str:
    """step_u with the profile by runs: nothing per instruction, not even the count (n gets a
    run's instructions where it ends); the run so far is counted before anything is compiled
    (CPU._compile folds the counted runs into the profile with the cycles of the code they
    ran)."""
    return _fill("""
        try:
            h, c = hc[pc]
        except KeyError:
            if pc != bs:
                @run_count(last="pc - 1", first="pc")
            h, c = compile_(pc)
        sched.now = cyc
        npc = h()
        cyc += c
        """)


@_piece
def straight(runs: bool, repeat: bool) -> str:
    """Instructions one after another until the loop's limit or a call for attention (both make
    lim[0] <= cyc: a call sets it to 0), the instruction that stopped it at pc, its next PC in
    npc; what a call for attention asks is done after it (`attention`).  `runs`: the profile by
    runs (a difference: a small int, pc + 1 would be a new one each time); `repeat`: a block
    repeat is on, its end is looked for (RE and RM as at the loop's start: an instruction that
    changes them calls for attention, and then the live registers decide, in `attention`; a
    block end is never a control transfer: it goes on at pc + 1 first).  Without one the loop
    has no block-end test at all.  (Straight-line code costs the handler call and three tests,
    the limit's last.)"""
    if runs:
        count = run_count(last="pc", first="npc")
        tests = _fill("""
            if npc - pc != 1:
                {count}
            """, count=count)
        if repeat:
            tests += "\n" + _fill("""
                elif pc == re_ and lim[0]:
                    {rptb}
                    if npc - pc != 1:
                        {count}
                """, rptb=rptb_count(), count=count)
    else:
        tests = _fill("""
            if npc == re1 and pc == re_ and lim[0]:
                {rptb}
            """, rptb=rptb_count()) if repeat else ""
    return _fill("""
        while True:
            {step}
            {tests}
            if cyc >= lim[0]:
                break
            pc = npc
        """, step=step_runs() if runs else step_u(), tests=tests)


@_piece
def plain(runs: bool) -> str:
    """The untimed loop without superblocks (`runs`: with the profile by runs): `straight`
    (with the block-end test while a block repeat is on) and what a call for attention asks,
    then the events due at the limit (`fire_due`), until run() must look."""
    return _fill("""
        while cyc < lim[0]:
            if re_ < 0:
                {flat}
            else:
                {repeat}
            if not lim[0]:
                {attention}
            pc = npc
        if not lim[0] or cyc >= end or not events_here:
            break
        {fire}
        """, flat=straight(runs, False), repeat=straight(runs, True), attention=attention(runs),
                 fire=fire_due(runs))


@_piece
def attention(runs: bool) -> str:
    """After `straight` stopped at a call for attention: the block end with the live registers
    (the instruction may have written ST/RS/RE/RC), a delayed branch's slots (CPU._slots), then
    on when run() would come straight back (`resume`); `runs`: a next PC these changed ends the
    run being counted (one the instruction went to itself was counted in `straight`)."""
    return _fill("""
        npc0 = npc
        if {live}:
            {rptb}
        if self._delay:
            npc, cyc, k = self._slots(npc, cyc, end)
            n += k
        {resume}
        {count}
        """, live=LIVE_END, rptb=rptb_count(), resume=resume(),
                 count=_fill("""
                     if npc != npc0 and npc - pc != 1:
                         {count}
                     """, count=run_count(last="pc", first="npc")) if runs else "")


@_piece
def step_u() -> str:
    """One instruction without a timing model: its handler, its base cycles, the profile."""
    return _fill("""
        try:
            h, c = hc[pc]
        except KeyError:
            h, c = compile_(pc)
        sched.now = cyc
        npc = h()
        cyc += c
        n += 1
        @profile()
        """)


@_piece
def block_u() -> str:
    """A superblock or trace `b` without a timing model: run it (the instructions before one that
    raised are counted), then count what it ran; res is None where it did not run."""
    return _fill("""
        try:
            res = b[0](cyc, lim, prof)
        except BaseException as e_:
            k = self._blk_index(b, e_.__traceback__)
            cyc += b[3][k]
            n += k
            pc = b[4][k]
            raise
        """)


@_piece
def block_done_u(trace: bool = False) -> str:
    """What a superblock or trace that ran j instructions leaves (j, npc = res)."""
    return _fill("""
        j = res[0]
        npc = res[1]
        self.block_instructions += j
        {trace}
        sched.now = cyc + b[3][j - 1]
        cyc += b[3][j]
        n += j
        pc = b[4][j - 1]
        """, trace="self.trace_runs += 1" if trace else "")


# ----------------------------------------------------------------------------------------------
# pieces of _timed
# ----------------------------------------------------------------------------------------------
ENTRY = "h, c, u, w, slow, x, rdy, base, fl"    # a timed code cache entry (CPU._compile)


@_piece
def entry_t() -> str:
    """The instruction at pc: its timed cache entry, compiled if it is not there."""
    return _fill("""
        try:
            {entry} = hc[pc]
        except KeyError:
            {entry} = compile_(pc)
        """, entry=ENTRY)


@_piece
def stages(d: str, e: str, ee: str, r: str = "", hw: bool = True) -> str:
    """The last instruction's stages for the model: D at `d`, R at `r` (d + 1), E at `e`, the end
    at `ee`; `hw`: the external bus is taken up to d - 1 (the fetches run up to D)."""
    return _fill("""
        {hw}
        model._d_prev = {d}
        model._r_prev = {r}
        model._e_prev = {e}
        model._ee = {ee}
        """, hw=f"model._ext_hw = {d} - 1" if hw else "", d=d, r=r or f"{d} + 1", e=e, ee=ee)


@_piece
def tell_model(guard: bool = True, reset: bool = True) -> str:
    """LAZY_STEADY: tell the model the pending bus cycles lz .. ld - 1 and the last steady
    instruction's stages (`guard`: only when some are pending; `reset`: none pending after)."""
    body = _fill("""
        ext.update(fromkeys(range(lz, ld), 1))
        @stages(d="ld", e="ld + 2", ee="lee")
        {reset}
        """, reset="lz = $NOT_PENDING" if reset else "")
    return "if lz != $NOT_PENDING:\n" + textwrap.indent(body, "    ") if guard else body


@_piece
def pend(at: str, test: str = "lz == $NOT_PENDING") -> str:
    """LAZY_STEADY: a fetch's bus cycles from `at` on join the pending ones (lz .. ld - 1) when
    they follow them, else those are told first (`test`: none are pending)."""
    return _fill("""
        if {test}:
            lz = {at}
        elif ld != {at}:
            # not adjacent to the cycles pending (after a flush): those first
            ext.update(fromkeys(range(lz, ld), 1))
            lz = {at}
        """, at=at, test=test)


@_piece
def slot(e: str, full: str) -> str:
    """The steady path's one internal data access a (acc[0]): its block's slot at R (ds + 1, a
    read) or E (`e`, a write) is taken when it has room, else `full` runs."""
    return _fill("""
        res = block_of_page[a[0] >> PAGE_BITS]
        if res >= 0:
            at = ds + 1 if a[1] == READ else {e}     # R / E
            b = busy[res]
            k = b.get(at, 0)
            if k < capacity[res]:
                b[at] = k + 1
            else:
                {full}
        """, e=e, full=full)


@_piece
def flushing(end: str, taken: str, untaken: str, gap: bool = False) -> str:
    """A flushing instruction placed by the steady path, as cost() does: a condition found false
    may leave it one unflushed cycle (untaken_branch_flushes); taken, it ends at `taken` (its
    base cycles from E) and the next fetch waits FLUSH_REFILL cycles before the end, its branch
    cycles x[6] counted as "branch"; untaken, it ends at `untaken` (one cycle).  `end`: the local
    for the end; `gap` (LAZY_STEADY's pending cycles): a taken one of more than one cycle leaves
    a gap in the fetches (the next one starts at end - 2)."""
    return _fill("""
        if npc != pc + 1 or untaken_flushes:
            {end} = {taken}
            model._fetch_after = {end} - FLUSH_REFILL
            sbr = x[6]
            s_base += base - sbr
            s_branch += sbr
            {gap}
        else:
            base = 1
            {end} = {untaken}
            s_base += 1
        """, end=end, taken=taken, untaken=untaken, gap=_fill("""
            if base > 1:
                # the next fetch starts at {end} - 2, after a gap
                ext.update(fromkeys(range(lz, ds), 1))
                lz = {end} - 2
            """, end=end) if gap else "")


@_piece
def writers(at: str) -> str:
    """The register-conflict windows of a group writer (w: the groups it writes): ready at
    `at`."""
    return _fill("""
        if w:
            for m in w:
                ready[m] = {at}
        """, at=at)


@_piece
def steady_count() -> str:
    """An instruction the steady path placed: its cost (wt the fetch's wait states), counted."""
    return _fill("""
        c = wt + base
        s_n += 1
        s_wait += wt
        """)


@_piece
def untaken(call: str) -> str:
    """The model's placement `call` (%b, %f: its base cycles and flushing flag) for an
    instruction at pc whose next PC is npc: an untaken flushing one counts one unflushed cycle
    unless untaken_branch_flushes."""
    return _fill("""
        flush = x[3]
        if flush and npc == pc + 1 and not untaken_flushes:
            {one}
        else:
            {all}
        """, one=call.replace("%b", "1").replace("%f", "False"),
                 all=call.replace("%b", "x[2]").replace("%f", "flush"))


@_piece
def ext_read(access: str, fetch: str) -> str:
    """One external data read `access` (the instruction's only access) on a bus free after its
    fetch, whose bus cycles run from `fetch` to ds - 1 (D at ds): the read at R = ds + 1 for
    1 + r cycles (r its wait states), E after it, the end after the base cycles; the model
    told at once (its bus cycles, stages, last read and the instruction's register windows)."""
    return _fill("""
        acc.clear()
        wr_ = model._wtab[{access}[2]]
        for k in range({fetch}, ds):
            ext[k] = 1
        rs = ds + 1
        r_end = rs + wr_
        for k in range(rs, rs + EXT_READ_CYCLES + wr_):
            ext[k] = 1
        model._ext_hw = model._last_ext_read_end = r_end
        base = x[2]
        ee = r_end + base
        @stages(d="ds", r="rs", e="r_end + 1", ee="ee", hw=False)
        @writers(at="ee + 1")
        """, access=access, fetch=fetch)


@_piece
def placed_count(waits: str, tell: bool = False) -> str:
    """AFTER_READ: an instruction the loop placed for the model, counted as the model's own: its
    cycles c (it ends at ee), beyond its base `waits` wait states at most, the rest memory
    (_place's split without register stall or DMA), summed in o_*; the model's prune counter
    (`tell`: the steady path's lazy state told first)."""
    return _fill("""
        c = ee - cyc
        k = c - base
        if k > {waits}:
            o_wait += {waits}
            o_mem += k - ({waits})
        else:
            o_wait += k
        o_base += base
        n_other += 1
        o_n += 1
        model._calls += 1
        if model._calls >= PRUNE_EVERY:
            model._calls = 0
            {tell}
            model._prune()
        """, waits=waits, tell="@tell_model()" if tell else "")


@_piece
def after_access(fast: str, end: str, gap: int) -> str:
    """The shape an external access placed on the free bus leaves: canonical when `fast`, never
    steady (the bus is taken up to `end`, past D); when not canonical (and AFTER_READ on) the
    next instruction comes to after_read_check with p_r = `end` and `gap` free cycles before
    the access."""
    return _fill("""
        fast = self._fast_mode = {fast}
        steady = False
        if after_read and not fast:
            pr = {end}
            pg = {gap}
        """, fast=fast, end=end, gap=str(gap))


@_piece
def after_read_check() -> str:
    """AFTER_READ: the instruction after an external read X (or write, after_write) placed on the
    steady shape's free bus (p_r: the access's last bus cycle; X's D at ds_X, the bus free
    there for pg cycles - 1 before a read, 2 before a write - then taken up to p_r; X's end
    the model's _ee), its handler run.  Its fetch of 1 + w cycles (w >= pg wait states) does
    not fit before the access, so _place puts it at p_r + 1 .. p_r + 1 + w; D follows at ds =
    p_r + w + 2, R at ds + 1, E at ds + 2 (when X ended by ds + 1).  Kept (p_r) when that is
    so - an external fetch of w >= pg with the cache off, not flushing, no register stall, no
    DMA on the bus, at most one data access, internal, whose slot (R or E) is free and is
    taken here - else p_r = -1 and the model places it.  (p_r >= 0 only where the shape is not
    steady, so xr and xw are None here and ds, wt are this instruction's.  The register stall
    and X's end after ds + 1 are guards: under the model's rules neither comes after a
    one-cycle X, whose windows end by its end + 1.  X sets p_r only when it leaves the
    pipeline out of the canonical shape, so that this instruction cannot take the loop's fast
    branch instead.)"""
    return _fill("""
        if x[4] >= 0 and not x[3] and len(acc) < 2 and not dma_ext and not cache.enabled:
            wt = model._wtab[x[4]]
            ds = p_r + wt + 2                   # D, after the fetch p_r + 1 .. p_r + 1 + wt
            if wt < pg or u and ready[u] > ds or model._ee > ds + 1:
                p_r = -1
            elif acc:
                a = acc[0]
                if not a[3]:
                    @slot(e="ds + 2", full="p_r = -1")
                elif a[1] == READ and a[2] < len(model._wtab):
                    xq = a                      # an external read itself: read_after
                else:
                    p_r = -1
        else:
            p_r = -1
        """)


@_piece
def after_write() -> str:
    """AFTER_READ: an external write W (xw) of a non-flushing instruction in the steady shape, as
    _place places it on the free bus: the fetch as the steady path's (cyc - 2 .. ds - 1), E at
    es = ds + 2, the write on the bus from es for EXT_WRITE_CYCLES + d cycles (d its wait
    states; one right after a read, which takes longer, is left to the model), the end the
    later of E's and the write's (its last cycle the next instruction's when
    posted_write_tail); its cycles beyond the base are wait states up to w + d, then memory.
    Counted as the model's own (after_read_place).  The next instruction's fetch finds the
    two cycles ds, ds + 1 free before the write (pg = 2): after_read_check."""
    return _fill("""
        acc.clear()
        wd = model._wtab[xw[2]]
        es = ds + 2
        for k in range(cyc - 2, ds):
            ext[k] = 1
        hw = es + EXT_WRITE_CYCLES + wd - 1
        for k in range(es, hw + 1):
            ext[k] = 1
        model._ext_hw = hw
        base = x[2]
        ee = es + base - 1
        k = hw + 1 - tail               # the write's end
        if k > ee:
            ee = k
        @stages(d="ds", e="es", ee="ee", hw=False)
        @writers(at="ee + 1")
        @placed_count(waits="wt + wd")
        @after_access(fast="ds == ee - 2", end="hw", gap=2)
        """)


@_piece
def read_after() -> str:
    """AFTER_READ: the instruction after_read_check kept whose one access is an external read xq
    (the firmware reads a converter right after starting it): its fetch as there (D at ds), the
    read on the bus free after it from R = ds + 1 for 1 + r cycles, E after it; its cycles
    beyond the base are wait states up to w + r, then memory.  The model is told at once, as
    after the first read (whose shape this leaves: the next instruction's fetch waits for this
    read, pr)."""
    return _fill("""
        @ext_read(access="xq", fetch="p_r + 1")
        @placed_count(waits="wt + wr_")
        @after_access(fast="not wr_ and base == 1", end="r_end", gap=1)
        """)


@_piece
def after_read_place() -> str:
    """AFTER_READ: the instruction after_read_check kept, placed as _place would: it ends at ds +
    1 + base, its cycles beyond the base are the fetch's wait states, then memory (the wait for
    the bus); the model counts it as one it placed (its prune counter, its totals at the
    loop's end).  Its fetch's bus cycles and stages are the steady path's lazy state (nothing
    is pending: the read's were told), and a one-cycle one leaves the steady shape."""
    return _fill("""
        acc.clear()
        base = x[2]
        ee = ds + 1 + base
        lz = p_r + 1
        ld = ds
        lee = ee
        @writers(at="ee + 1")
        @placed_count(waits="wt", tell=True)
        fast = steady = self._fast_mode = base == 1
        """)


@_piece
def block_t(trace: bool) -> str:
    """A superblock (SUPERBLOCKS) or trace (TRACES) `b` with a timing model, in the steady shape:
    run it; its prefix table b[3][j] places the j instructions it ran as the steady path would
    one by one; a trace keeps the steady path's lazy state going (its fetches' bus cycles join
    the pending ones), a superblock finds it told.  Then pnpc: -3 (done, pc the last one) or the
    next PC of the instruction whose handler ran in it but which it could not place (pc, its
    entry unpacked: placed below as the loop would have); an exception in it goes on up, pc
    the instruction that raised."""
    if trace:
        place = """
            if not lazy:
                for s0, e0 in t[11]:
                    ext.update(zip(range(c0 + s0, c0 + e0), ones))
                @stages(d="c0 + t[1]", e="c0 + t[2]", ee="cyc")
            else:
                @pend(at="c0 - 2")
                g = t[12]
                if g is not None:
                    # fetch gaps after flushing instructions
                    ext.update(fromkeys(range(lz, c0 + g[0]), 1))
                    for s0, e0 in g[1]:
                        ext.update(fromkeys(range(c0 + s0, c0 + e0), 1))
                    lz = c0 + g[2]
                ld = c0 + t[1]
                lee = cyc
            """
    else:
        place = """
            ext.update(zip(range(c0 - 2, c0 + t[1]), ones))
            @stages(d="c0 + t[1]", e="c0 + t[2]", ee="cyc")
            """
    return _fill("""
        self._fast_mode = False
        err = None
        try:
            res = b[0](cyc, lim, ready, busy, acc, prof)
        except BaseException as e_:
            res = (self._blk_index(b, e_.__traceback__), 0, False)
            err = e_
        if res is not None:
            j, npc, failed = res
            if j:
                self.block_instructions += j
                {count}
                t = b[3][j]
                c0 = cyc
                cyc = c0 + t[0]
                {place}
                if t[4] is not None:
                    model._fetch_after = c0 + t[4]
                for m, o in t[5]:
                    ready[m] = c0 + o
                s_base += t[6]
                s_branch += t[7]
                s_wait += t[8]
                if (s_n + j) // PRUNE_EVERY != s_n // PRUNE_EVERY:
                    {tell}
                    # as the steady path prunes: after the instruction that makes the count a
                    # multiple (what came after is kept)
                    model._ee = c0 + b[3][PRUNE_EVERY - s_n % PRUNE_EVERY][0]
                    model._prune()
                    model._ee = cyc
                s_n += j
                fast = steady = t[9]
                sched.now = c0 + t[10]
            if err is not None:
                pc = b[4][j]
                raise err
            if failed:
                # its handler ran; placed below as the loop would have
                pc = b[4][j]
                {trace_end}
                {entry} = b[5][j]
                pnpc = npc
            else:
                pc = b[4][j - 1]
                pnpc = -3
        """, count="self.trace_runs += 1" if trace else "", place=textwrap.dedent(place).strip(),
                 tell="@tell_model()" if trace else "", entry=ENTRY,
                 trace_end="if pc not in self._trace_ends:\n    self._trace_end(pc)" if trace
                 else "")


# ----------------------------------------------------------------------------------------------
# the templates
# ----------------------------------------------------------------------------------------------
FAST = '''
def _fast(self, limit: int) -> None:
    """The hot loop: straight-line code, standard branches and RPTB ends; superblocks (see
    SUPERBLOCKS and _block) where they may run whole before the limit."""
    @enter()
    prof = self._profile          # (the runs the untimed loop counts are folded in when read)
    pc = self.pc
    cyc = self.cycles
    n = 0
    re_, re1 = self._block_end()
    tracing = self._traces
    blocks = self._block_table(False, prof, tracing) if self.superblocks or tracing \\
        else None
    end = self._run_end
    events_here = self.events_in_loop
    runs = self._runs if prof is not None and blocks is None and self.run_profile else None
    bs = pc                     # (the profile by runs: where the run being counted started)
    @tables(owner="_trace_prof_u")
    try:
        while tracing and cyc < lim[0]:
            # traces (TRACES): one where there is one, else the loop below to the next
            # control transfer, where one may start
            b = blocks.get(pc, _MISSING)
            if b is _MISSING or b is not None and re_ in b[1]:
                b = block_at(blocks, pc, re_, False, prof, True)
            if b is not None:
                @block_u()
            if b is not None and res is not None:
                @block_done_u(trace=True)
                @block_end()
                pc = npc
                continue
            while cyc < lim[0]:
                @step_u()
                if npc != pc + 1:
                    # a control transfer (not an RPTB end: that goes on at pc + 1 first)
                    brl[pc] = npc
                    if not lim[0]:
                        @resume()
                    pc = npc
                    break
                @block_end(next_known=True, back=True)
                    pc = npc
                    if back:
                        break       # (the block went back: a trace may start there)
                    continue
                pc = npc
        while blocks is None and runs is None:
            # without superblocks: the loop at the end without their tests
            @plain(runs=False)
        while blocks is None and runs is not None:
            # the same with the profile by runs (RUN_PROFILE)
            @plain(runs=True)
        while not tracing and cyc < lim[0]:
            res = None
            if blocks is not None:
                b = block_at(blocks, pc, re_, False, prof)
                if b is not None:
                    @block_u()
            if res is not None:
                @block_done_u()
            else:
                @step_u()
            @block_end()
            pc = npc
    finally:
        if runs is not None and pc != bs:
            @run_count(last="pc - 1", first="pc")
        @leave(count="n")
'''

TIMED = '''
def _timed(self, limit: int) -> None:
    """The hot loop with a timing model (see the module docstring): instructions with ideal
    fetch and data are charged here while the model's pipeline is canonical; the others go to
    the model.  Delay slots, RPTS, observers and LOPOWER leave for `_step`.  Hot path: the
    fast branch costs one tuple unpack, two tests and, for group writers, the window update.

    The steady path (model.steady_path, emulator.timing.STEADY_PATH): the firmware's shape,
    an uncached external fetch on a free bus in a pipeline that fetches at `_ee - 2`, with at
    most one data access, internal and to a free slot, and no register stall, is placed here
    with `_place`'s own arithmetic for that case: the fetch takes the bus at fs = cyc - 2 for
    1 + w cycles (w its wait states), D starts at fs + w + 1, R (a read) at fs + w + 2, E (a
    write) at cyc + w + 1 and lasts the base cycles: cost w + base, w of it "wait".  A
    one-cycle or flushing instruction leaves the shape again (`steady`).  One external read
    (a device) of a non-flushing instruction in that shape takes the bus at R = fs + w + 2
    for 1 + r cycles (the bus is free after the fetch), E follows it: cost w + r + base, w + r
    of it "wait", and the model says whether the shape holds after it.  Anything else goes
    to `cost` and the model says whether the shape holds (TimingModel.steady_shape).  The
    totals of these instructions are added at the end (they are sums).

    LAZY_STEADY: while the shape holds the steady path runs in a loop of its own and keeps
    what it would store into the model in locals - the external bus cycles its fetches take
    (one run of cycles, lz .. ld - 1, written at once with dict.fromkeys) and the last
    instruction's stages (D at ld, R at ld + 1, E at ld + 2, the end at lee) - and tells the
    model before anything else reads or changes it: the other paths, a prune, a superblock,
    the loop's end (a device the handler calls does not read the model).  An instruction
    whose fetch only takes the bus (PLACE_FETCH_ONLY) goes to TimingModel.place_fetch.

    AFTER_READ: an external write in the steady shape (after_write), and the instruction
    after such an external read or write, whose fetch waits for the bus the access holds
    (after_read_check), are placed here too; the latter leaves the steady shape again.  The
    firmware's device accesses and EPROM constants no longer take two trips to the model.

    SLOTS_IN_LOOP: a delayed branch's slots run in the outer path, counted down there
    (resume, slot_countdown), not one `_step` each."""
    @enter()
    model = self._timing
    cost = model.cost
    place = model._place
    ready = model._ready
    cache = model.cache
    ext = model._busy[RES_EXT]
    busy = model._busy
    capacity = model._capacity
    block_of_page = BLOCK_OF_PAGE
    use_steady = model.steady_path and not model.settings.notes
    untaken_flushes = model.settings.untaken_branch_flushes
    acc = self._acc
    acc.clear()
    prof = self._profile          # (the runs the untimed loop counts are folded in when read)
    pc = self.pc
    cyc = self.cycles
    n_fast = 0                  # instructions charged here at their base cycles
    c_fast = 0                  # and their cycles
    n_other = 0                 # instructions timed by the model
    n_flush = 0                 # flushing instructions charged here (their branch cycles)
    s_n = s_base = s_branch = s_wait = 0     # the steady path's instructions and causes
    # the steady path's lazy model state (LAZY_STEADY): lz is not NOT_PENDING while the model
    # has not been told yet of the external bus cycles lz .. ld - 1 the fetches took and of
    # the last steady instruction's stages (D at ld, R at ld + 1, E at ld + 2, ends at lee)
    lazy = self.lazy_steady
    lz = $NOT_PENDING
    ld = lee = -1
    fromkeys = dict.fromkeys
    if model._ee != cyc:
        model.sync(cyc)
    fast = self._fast_mode = model.canonical()
    steady = use_steady and model.steady_shape()
    re_, re1 = self._block_end()
    # traces (TRACES) or superblocks (SUPERBLOCKS): traces are looked for where the steady
    # path's own loop reaches a branch's next PC, superblocks at each instruction
    tracing = self._traces and use_steady
    blocks = self._block_table(True, prof, tracing) if (self.superblocks or tracing) and \\
        use_steady else None
    @tables(owner="_trace_prof")
    ones = itertools.repeat(1)
    inner = lazy and (blocks is None or tracing)
    # (use_steady: notes off)
    fetch_only = self.place_fetch_only and use_steady
    place_fetch = model.place_fetch
    prune_mask = PRUNE_EVERY - 1
    # AFTER_READ: pr >= 0 the last bus cycle of an external read or write just placed (the
    # next instruction's fetch waits for it; pg the cycles free before it); o_*: the
    # instructions the loop placed for the model, and their causes
    after_read = self.after_read and lazy
    # SLOTS_IN_LOOP: dl the delayed branch's slots still to run here (dnew: the branch
    # itself is the instruction being finished)
    slots_here = self.slots_in_loop
    dl = 0
    dnew = False
    pr = pg = -1
    tail = 2 if model.settings.posted_write_tail else 1
    dma_ext = model._dma[RES_EXT]
    o_n = o_base = o_wait = o_mem = 0
    try:
        while cyc < lim[0]:
            pnpc = -1       # -2: the entry is fetched; -3: done; >= 0: its handler ran, npc
            if blocks is None:
                pass
            elif tracing:
                # a trace (TRACES): as a superblock below, but the steady path's lazy state
                # goes on through it
                if steady and not cache.enabled and not dl:
                    b = blocks.get(pc, _MISSING)
                    if b is _MISSING or b is not None and re_ in b[1]:
                        b = block_at(blocks, pc, re_, True, prof, True)
                    if b is not None:
                        @block_t(trace=True)
            elif steady and not cache.enabled and not dl:
                # a superblock (SUPERBLOCKS, _block): its instructions in the steady shape
                # are placed by its prefix table, as the steady path below would one by one
                b = block_at(blocks, pc, re_, True, prof, tracing)
                if b is not None:
                    @tell_model()
                    @block_t(trace=False)
            if inner and steady and pnpc == -1 and not cache.enabled and not dl:
                # the steady path's own loop (LAZY_STEADY): the steady path below, for one
                # instruction after another while the shape holds; an instruction it may not
                # place goes on below (its handler run, pnpc its next PC), as does one whose
                # fetch is not external (pnpc -2)
                fm0 = self._fast_mode
                self._fast_mode = False
                # the pending bus cycles end where this instruction's fetch starts (each
                # instruction placed here keeps it so: see the flush below)
                fresh = lz == $NOT_PENDING
                @pend(at="cyc - 2", test="fresh")
                n0 = s_n
                lim0 = lim[0]       # lim[0] (set again below where it changes), or 0: stop
                while cyc < lim0:
                    @entry_t()
                    if rdy < 0:
                        pnpc = -2
                        if s_n == n0:
                            self._fast_mode = fm0   # as it was for the loop below
                        # code from ideal memory: not here again until a placement asks the
                        # model for the shape again (so that a loop in internal RAM does not
                        # try this loop at each instruction; exact either way: steady only
                        # says where an instruction may be placed by the steady arithmetic)
                        steady = False
                        break
                    sched.now = cyc
                    npc = h()
                    if cache.enabled:
                        pnpc = npc
                        break
                    wt = model._wtab[rdy]
                    ds = cyc + wt - 1                       # D starts (fs + w + 1)
                    if u and ready[u] > ds:
                        pnpc = npc
                        break
                    if acc:
                        if len(acc) > 1:
                            pnpc = npc
                            break
                        a = acc[0]
                        if a[3]:
                            pnpc = npc
                            break
                        @slot(e="ds + 2", full="pnpc = npc\\nbreak")
                        acc.clear()
                    ld = ds
                    if fl:
                        if tracing:
                            brl[pc] = npc
                            if blocks.get(npc, 0) is not None:
                                lim0 = 0    # (a trace may start at a branch's next PC)
                        @flushing(end="lee", taken="ds + 1 + base", untaken="ds + 2", gap=True)
                    else:
                        lee = ds + 1 + base
                        s_base += base
                        if base != 1:
                            steady = fast = False
                    @writers(at="lee + 1")
                    @steady_count()
                    if not s_n & prune_mask:
                        @tell_model(guard=False, reset=False)
                        model._prune()
                        lz = lee - 2
                        fresh = False
                        n0 = -1
                    cyc += c
                    @profile()
                    @block_end(also="lim0", timed=True)
                    pc = npc
                    if not steady:
                        break
                if fresh and s_n == n0:
                    lz = $NOT_PENDING       # none placed: nothing pending
                if pnpc == -1:
                    continue
            if pnpc != -3:
                if pnpc == -1:
                    @entry_t()
                sched.now = cyc
                if fast and not slow and not (u and ready[u] >= cyc):
                    @tell_model()
                    npc = h()
                    if acc:
                        # an access the model must time (external, or a full internal slot)
                        model.sync(cyc)
                        c = cost(x[0], pc, acc, npc != pc + 1)[0]
                        acc.clear()
                        fast = self._fast_mode = model.canonical()
                        steady = False          # asked again after the next cost()
                        n_other += 1
                    else:
                        @writers(at="cyc + c + 1")
                        if c > 1:
                            n_flush += 1
                        n_fast += 1
                        c_fast += c
                else:
                    # the model times it: a slow fetch, a register stall, a non-canonical
                    # pipeline
                    self._fast_mode = False
                    npc = h() if pnpc < 0 else pnpc
                    # the steady path (the docstring); the fetch is not in acc (the order of
                    # the accesses given to cost() does not matter but for the data among
                    # themselves)
                    xr = xw = None
                    if steady and x[4] >= 0 and len(acc) < 2 and not cache.enabled:
                        wt = model._wtab[x[4]]
                        ds = cyc + wt - 1                       # D starts (fs + w + 1)
                        es = ds + 2                             # E starts
                        if u and ready[u] > ds:
                            es = 0
                        elif acc:
                            a = acc[0]
                            if a[3]:
                                es = 0
                                if not x[3] and a[2] < len(model._wtab):
                                    if a[1] == READ:
                                        xr = a      # an external read: placed below
                                    elif after_read and \
                                            model._last_ext_read_end != ds + 1:
                                        xw = a      # an external write (AFTER_READ): below
                            else:
                                @slot(e="es", full="es = 0")
                    else:
                        es = 0
                    if es:
                        if acc:
                            acc.clear()
                        base = x[2]
                        if not lazy:
                            for k in range(cyc - 2, ds):
                                ext[k] = 1              # the bus is free after _ext_hw
                            model._ext_hw = ds - 1
                        else:
                            @pend(at="cyc - 2")
                        if x[3]:
                            @flushing(end="ee", taken="es + base - 1", untaken="es")
                            fast = True
                        else:
                            ee = es + base - 1
                            s_base += base
                            fast = steady = base == 1
                        if lazy:
                            ld = ds
                            lee = ee
                        else:
                            @stages(d="ds", e="es", ee="ee", hw=False)
                        @writers(at="ee + 1")
                        @steady_count()
                        if not s_n & prune_mask:
                            @tell_model()
                            model._prune()
                    else:
                        @tell_model()
                        p_r = pr            # (AFTER_READ: an external access just placed)
                        pr = -1
                        xq = None
                        if p_r >= 0:
                            @after_read_check()
                        if xr is not None:
                            # one external read (a device): _place's arithmetic for it on the
                            # free bus: the fetch as above, the read at R = ds + 1 for 1 + r
                            # cycles (r its wait states), E after it; cost w + r + base, w + r
                            # of it "wait"; the pipeline leaves the steady shape (the next
                            # fetch waits for the bus)
                            @ext_read(access="xr", fetch="cyc - 2")
                            c = ee - cyc
                            s_n += 1
                            s_base += base
                            s_wait += wt + wr_
                            if not s_n & prune_mask:
                                model._prune()
                            # the shape left (canonical(), steady_shape()): fetching may start
                            # at D (ds, the flush window is older), the end is ee = ds + 1 +
                            # r + base, and the bus is taken up to r_end > ds
                            @after_access(fast="not wr_ and base == 1", end="r_end", gap=1)
                        elif xw is not None:
                            @after_write()
                        elif p_r >= 0:
                            if xq is None:
                                @after_read_place()
                            else:
                                @read_after()
                        elif fetch_only and not acc and x[4] >= 0 and not cache.enabled:
                            # its fetch its only access (TimingModel.place_fetch)
                            if model._ee != cyc:
                                model.sync(cyc)
                            @untaken(call="c, fast, steady = place_fetch(%b, %f, u, x[5], x[4])")
                            self._fast_mode = fast
                            n_other += 1
                        else:
                            fetch = x[1]
                            if fetch is not None:
                                acc.append(fetch)
                            if model._ee != cyc:
                                model.sync(cyc)
                            if use_steady:
                                # cost() without its lookups and causes dict
                                # (TimingModel._place lean)
                                @untaken(call="c = place(%b, %f, u, x[5], acc, '', True)[0]")
                            else:
                                c = cost(x[0], pc, acc, npc != pc + 1)[0]
                            acc.clear()
                            fast = self._fast_mode = model.canonical()
                            steady = use_steady and model.steady_shape()
                            n_other += 1
                cyc += c
                @profile()
            @block_end(timed=True)
            @slot_countdown()
            pc = npc
    finally:
        @tell_model(reset=False)
        acc.clear()
        self._fast_mode = False
        @leave(count="n_fast + n_other + s_n")
        # the model's totals for the instructions charged here: base, and FLUSH_BRANCH of
        # each flushing instruction as "branch" (the model's own split)
        model.note_fast(n_fast, c_fast, n_flush)
        if s_n:
            model.note_steady(s_n, s_base, s_branch, s_wait)
        if o_n:
            model.note_placed(o_n, o_base, o_wait, o_mem)
            self.after_read_placed += o_n
'''

RPTB_END = '''
def _rptb_end(self, pc: int, npc: int) -> int:
    """The block end of `_step` (the careful path) after the instruction at `pc` whose next PC is
    `npc`: the next PC (RS when the repeat goes back); the repeat's end ends RPTS too."""
    r = self.r
    if ''' + LIVE_END + ''':
        @rptb_count(done="self._rpts = False")
    return npc
'''

TEMPLATES = {"_fast": FAST, "_timed": TIMED, "_rptb_end": RPTB_END}

_MACRO = re.compile(r"( *)@(\w+)\((.*)\)")


def _expand(text: str, where: str) -> list:
    out = []
    for line in text.split("\n"):
        m = _MACRO.fullmatch(line)
        if m is None:
            out.append(line)
            continue
        indent, name, args = m.groups()
        if name not in _PIECES:
            raise ValueError(f"{where}: no piece {name!r} ({line.strip()})")
        kw = eval(f"dict({args})", {"__builtins__": {}, "dict": dict})
        for piece_line in _expand(_PIECES[name](**kw), f"{where} @{name}"):
            out.append(indent + piece_line if piece_line.strip() else "")
    return out


def source(name: str) -> str:
    """The generated source of `name` (a key of TEMPLATES)."""
    text = "\n".join(_expand(TEMPLATES[name].strip("\n"), f"emulator.loops {name}")) + "\n"
    return string.Template(text).substitute(CONSTANTS)


def filename(name: str) -> str:
    """The name the code of loop `name` carries (tracebacks, profiles)."""
    return f"<emulator.loops CPU.{name}: python -m emulator.loops {name}>"


def method(name: str, ns: dict):
    """Loop `name` compiled in `ns` (cpu.py's globals: the names the loop uses are looked up
    there, as a method written in cpu.py would), its source put in linecache for tracebacks."""
    src = source(name)
    fn = filename(name)
    linecache.cache[fn] = (len(src), None, src.splitlines(True), fn)
    loc = {}
    exec(compile(src, fn, "exec", dont_inherit=True), ns, loc)
    f = loc[name]
    f.__qualname__ = f"CPU.{name}"
    f.__module__ = ns["__name__"]
    return f


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    names = argv or list(TEMPLATES)
    for n in names:
        if n not in TEMPLATES:
            print(f"python -m emulator.loops: no loop {n!r} (one of {', '.join(TEMPLATES)})",
                  file=sys.stderr)
            return 2
    for n in names:
        sys.stdout.write(f"# {filename(n)}\n{source(n)}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
