"""Two metrics.json documents compared apart from what is about the run rather than its results:
times (every ``*_s``, ``seconds``, the timing samples, speed probes and phases), dates, the command, the
settings, the machines and workers, cache bookkeeping (``cached``, keys) and file names."""
from __future__ import annotations

import math
import re

VOLATILE = re.compile(r"(^|_)(s|seconds|wall_s|first_frame_s|with_s|without_s|cost_s|noise_s|shadow_pass_s|"
                      r"created|command|cached|key|file|page|exit_status|runs|finished)$")
ABOUT_THE_RUN = ("timings", "timing_samples", "speed_probe", "phases", "versions", "machine", "settings", "source")


def differences(a, b, path=()) -> list[tuple]:
    """Every differing leaf as (key path, a's value, b's value); floats compared exactly."""
    last = path[-1] if path else ""
    if isinstance(last, str) and (VOLATILE.search(last) or last in ABOUT_THE_RUN):
        return []
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                if not (VOLATILE.search(k) or k in ABOUT_THE_RUN):
                    out.append((path + (k,), a.get(k, "<missing>"), b.get(k, "<missing>")))
            else:
                out += differences(a[k], b[k], path + (k,))
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [(path, f"{len(a)} items", f"{len(b)} items")]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in differences(x, y, path + (i,))]
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return []
    return [] if a == b else [(path, a, b)]
