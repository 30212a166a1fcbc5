"""The speed probe's own spread by its length: ``python -m tests.validation.probe_spread [ROUNDS]``.

For lanes of 2^16 (validation.machine.PROBE_LANES, about 0.5 ms here), 2^19 and 2^22 (about 10
and 80 times as long), ROUNDS rounds of 20 probes each, the lengths interleaved round by round so
that the machine's state hits them alike; prints per length the median, the relative median
absolute deviation of each round (the steadiness compare asks for: within 5 % for x 1.1) and the
spread of the rounds' medians (how far two runs' probes differ on unchanged code)."""
from __future__ import annotations

import sys

from validation.machine import speed_probe
from validation.timings import median, relative_mad

LENGTHS = (1 << 16, 1 << 19, 1 << 22)


def main(rounds: int = 10) -> None:
    for lanes in LENGTHS:
        speed_probe(lanes=lanes)                     # compiled once, untimed
    spreads: dict[int, list[float]] = {n: [] for n in LENGTHS}
    medians: dict[int, list[float]] = {n: [] for n in LENGTHS}
    for _ in range(rounds):
        for lanes in LENGTHS:
            xs = [speed_probe(lanes=lanes) for _ in range(20)]
            spreads[lanes].append(relative_mad(xs))
            medians[lanes].append(median(xs))
    for lanes in LENGTHS:
        m = medians[lanes]
        steady = sum(s <= 0.05 for s in spreads[lanes])
        print(f"lanes 2^{lanes.bit_length() - 1}: median {1e3 * median(m):.2f} ms; a round's spread (MAD / median) "
              f"median {100 * median(spreads[lanes]):.1f} %, max {100 * max(spreads[lanes]):.1f} %, within 5 % in "
              f"{steady} of {rounds}; rounds' medians {1e3 * min(m):.2f}-{1e3 * max(m):.2f} ms "
              f"(x {max(m) / min(m):.2f})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10)
