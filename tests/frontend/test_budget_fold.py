"""The budget meter's block-wise numpy fold of the CPU's record against the entry-at-a-time rule
of its docstring (a tick opens at a TINT0 taken with none open, closes at the next IDLE; TINT0s
while open are misses; every interrupt's entry cycles count; TINT0 latency = after - match),
on random records cut into random blocks."""
import random

import numpy as np

from frontend.budget import BudgetMeter, Tick
from emulator.cpu import LOG_IDLE, LOG_INTERRUPT, TINT0


def _reference(entries):
    ticks, lat, entry_total, missed, open_ = [], [], 0, 0, None
    for kind, bit, before, after, entry, match in entries:
        if kind == LOG_IDLE:
            if open_ is not None:
                ticks.append(Tick(open_[0], after, open_[1]))
                open_ = None
            continue
        entry_total += entry
        if bit != TINT0:
            continue
        if match >= 0:
            lat.append(after - match)
        if open_ is not None:
            open_ = (open_[0], open_[1] + 1)
            missed += 1
        else:
            open_ = (before, 0)
    return ticks, lat, entry_total, missed, open_


class _FakeCPU:
    def __init__(self, blocks):
        self.blocks = list(blocks)

    def enable_budget_log(self):
        pass

    def take_log_array(self):
        b = self.blocks.pop(0) if self.blocks else []
        return np.asarray(b, dtype=np.int64).reshape(-1, 6)

    def take_profile(self):
        return {}


def test_fold_matches_the_rule_on_random_records():
    rnd = random.Random(5)
    for trial in range(400):
        entries, cyc = [], 0
        for _ in range(rnd.randrange(0, 60)):
            cyc += rnd.randrange(1, 50)
            r = rnd.random()
            if r < 0.35:
                entries.append((LOG_INTERRUPT, TINT0, cyc, cyc + 6, 6,
                                cyc - rnd.randrange(0, 9) if rnd.random() < 0.8 else -1))
            elif r < 0.55:
                entries.append((LOG_INTERRUPT, rnd.choice([0, 1, 9, 10]), cyc, cyc + 5, 5, -1))
            else:
                entries.append((LOG_IDLE, 0, cyc, cyc, 0, -1))
        cuts = sorted(rnd.sample(range(len(entries) + 1), min(len(entries) + 1,
                                                               rnd.randrange(1, 6))))
        blocks = [entries[a:b] for a, b in zip([0] + cuts, cuts + [len(entries)])]
        meter = BudgetMeter(_FakeCPU(blocks))
        for _ in blocks:
            meter.update()
        ticks, lat, entry_total, missed, open_ = _reference(entries)
        assert meter.ticks == ticks, trial
        assert meter.latencies == lat
        assert meter.entry_cycles == entry_total
        assert meter.missed_ticks == missed
        assert meter._open == open_
