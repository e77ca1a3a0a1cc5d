"""Snapshots of a machine's whole state, put back in place.

`take(*roots)` records everything a run can change that is reachable from the roots (a board,
or a bare machine's CPU, bus and scheduler): the compiled machine as its own bytes
(`Machine.save_state`, emulator/_ccore/snapshot.c), and every Python object of this project's
packages, list, dict, set, bytearray and random generator (numpy's, or its bit generator) by their
contents.  `restore(snap)` puts those contents back into the *same* objects, so every reference
between them (callbacks, closures over a register list, a device's bound method in the event
queue) stays valid; objects made after the snapshot are simply no longer referenced.

What is not recorded (our choices):
- functions, classes, modules, numbers, strings, tuples and other immutable values: kept by
  reference (a tuple's members are recorded when they are mutable);
- instances of a class with `_SNAPSHOT_SHARED = True`: the run's inputs, which a run never
  changes (a trace, an image, a board file's spec); instances of frozen dataclasses (values);
- attributes a class names in `_SNAPSHOT_SKIP`: what belongs to the one who drives the machine
  (a debugger's breakpoints and observers) or caches the class rebuilds itself;
- numpy arrays: a run makes new ones (a feed's ticks, a block of converter codes) and never
  changes one in place; the large ones are its inputs (trace columns).  Kept by reference.
Before an object of a class with `_snapshot_taking()` is recorded, that is called (to settle what
it keeps pending against an attribute it skips: the Python core's counted runs).
After a restore each recorded object whose class has `_snapshot_restored(changed)` is told which
containers' contents changed (their ids), to drop what it cached about them (the Python core's
compiled instructions of a page whose words changed).
"""
from __future__ import annotations

import zlib
from fractions import Fraction
from itertools import chain

#: zlib level of the compiled machine's bytes (1: about 12x smaller for 1.5 ms per snapshot)
SNAPSHOT_COMPRESSION = 1
#: the packages whose objects are recorded attribute by attribute
PACKAGES = frozenset({"emulator", "peripherals", "traces", "firmware"})

_ATOMIC = (int, float, complex, str, bytes, bool, type(None), range, type, frozenset, Fraction)
_PLAIN = frozenset(_ATOMIC)
_TUPLES = frozenset({tuple})


def _push(stack, items) -> None:
    """The members of a container that may hold state (a page of numbers holds none, nor a queue
    of tuples of numbers: a feed's (tick, time, ...) entries)."""
    types = set(map(type, items))
    if types <= _PLAIN or types == _TUPLES and set(map(type, chain.from_iterable(items))) <= _PLAIN:
        return
    stack.extend(items)
_LIST, _DICT, _SET, _BYTES, _RNG, _BITS, _OBJ, _SLOTS = range(8)


class Snapshot:
    """One recorded state: `meta` is the caller's (cycle, instruction count, ...); `nbytes` an
    estimate of the memory it holds."""
    __slots__ = ("entries", "machines", "nbytes", "meta")

    def __init__(self, entries, machines, nbytes, meta):
        self.entries, self.machines, self.nbytes, self.meta = entries, machines, nbytes, meta


def _ours(obj) -> bool:
    mod = type(obj).__module__ or ""
    return mod.split(".", 1)[0] in PACKAGES


_SKIPS: dict[type, frozenset] = {}


def _skip(cls) -> frozenset:
    got = _SKIPS.get(cls)
    if got is not None:
        return got
    names = set()
    for k in cls.__mro__:
        names.update(k.__dict__.get("_SNAPSHOT_SKIP", ()))
    got = _SKIPS[cls] = frozenset(names)
    return got


def _slot_names(cls) -> list[str]:
    out = []
    for k in cls.__mro__:
        s = k.__dict__.get("__slots__", ())
        out.extend([s] if isinstance(s, str) else s)
    return [n for n in out if n not in ("__dict__", "__weakref__")]


def take(*roots, meta=None) -> Snapshot:
    """Record the state reachable from roots (module docstring)."""
    import numpy as np
    from collections import deque
    entries, machines = [], []
    seen: set[int] = set()
    stack = list(roots)
    nbytes = 0
    while stack:
        x = stack.pop()
        if isinstance(x, _ATOMIC) or id(x) in seen:
            continue
        seen.add(id(x))
        t = type(x)
        if t is list or t is deque:
            saved = list(x)
            entries.append((x, _LIST, saved))
            nbytes += 8 * len(x) + 56
            _push(stack, saved)
        elif t is dict:
            items = list(x.items())
            entries.append((x, _DICT, items))
            nbytes += 24 * len(items) + 64
            _push(stack, x.keys())
            _push(stack, x.values())
        elif t is set:
            entries.append((x, _SET, list(x)))
            nbytes += 8 * len(x) + 64
            _push(stack, x)
        elif t is tuple:
            _push(stack, x)
        elif t is bytearray:
            entries.append((x, _BYTES, bytes(x)))
            nbytes += len(x)
        elif t is np.ndarray:
            continue
        elif isinstance(x, np.random.Generator):
            entries.append((x, _RNG, x.bit_generator.state))
            nbytes += 5000
        elif isinstance(x, np.random.BitGenerator):
            entries.append((x, _BITS, x.state))
            nbytes += 5000
        elif t.__name__ == "Machine" and t.__module__ == "emulator._c31":
            blob = zlib.compress(x.save_state(), SNAPSHOT_COMPRESSION)
            machines.append((x, blob))
            nbytes += len(blob)
        elif hasattr(x, "__self__") and hasattr(x, "__func__"):      # a bound method
            stack.append(x.__self__)
        elif _ours(x):
            if getattr(t, "_SNAPSHOT_SHARED", False):
                continue
            if hasattr(t, "_snapshot_taking"):
                x._snapshot_taking()
            params = getattr(t, "__dataclass_params__", None)
            if params is not None and params.frozen:
                continue                     # a value
            skip = _skip(t)
            d = getattr(x, "__dict__", None)
            if d is not None:
                items = {k: v for k, v in d.items() if k not in skip}
                entries.append((x, _OBJ, items))
                nbytes += 24 * len(items) + 64
                _push(stack, items.values())
            slots = _slot_names(t)
            if slots:
                vals = [(n, getattr(x, n)) for n in slots if n not in skip and hasattr(x, n)]
                entries.append((x, _SLOTS, vals))
                nbytes += 16 * len(vals)
                stack.extend(v for _, v in vals)
    return Snapshot(entries, machines, nbytes, meta)


def restore(snap: Snapshot) -> None:
    """Put the recorded state back into the same objects (module docstring)."""
    changed: set[int] = set()
    hooked = []
    for x, kind, saved in snap.entries:
        if kind == _LIST:
            if len(x) != len(saved) or x != saved:
                if type(x) is list:
                    x[:] = saved
                else:
                    x.clear()
                    x.extend(saved)
                changed.add(id(x))
        elif kind == _DICT:
            x.clear()
            x.update(saved)
        elif kind == _SET:
            x.clear()
            x.update(saved)
        elif kind == _BYTES:
            x[:] = saved
        elif kind == _RNG:
            x.bit_generator.state = saved
        elif kind == _BITS:
            x.state = saved
        elif kind == _OBJ:
            skip = _skip(type(x))
            d = x.__dict__
            for k in [k for k in d if k not in skip and k not in saved]:
                del d[k]
            d.update(saved)
            if hasattr(type(x), "_snapshot_restored"):
                hooked.append(x)
        elif kind == _SLOTS:
            for n, v in saved:
                setattr(x, n, v)
    for m, blob in snap.machines:
        m.load_state(zlib.decompress(blob))
    for x in hooked:
        x._snapshot_restored(changed)
