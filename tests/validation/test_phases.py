"""validation.phases: seconds per phase, in the run's order, added up."""
import time

import pytest

from validation.phases import RUN_PHASES, Phases, summed


def test_a_phase_timed_twice_adds_up_and_phases_keep_the_runs_order():
    p = Phases()
    p.add("pages", 1.5)
    p.add("references", 2.0)
    p.add("mine", 0.25)                   # not one of the run's: after them
    p.add("references", 0.5)
    assert p.as_dict() == {"references": 2.5, "pages": 1.5, "mine": 0.25}
    assert list(p.as_dict()) == ["references", "pages", "mine"]


def test_timed_adds_the_wall_time_inside_also_when_it_raises():
    p = Phases()
    with p.timed("metrics"):
        time.sleep(0.05)
    with pytest.raises(RuntimeError), p.timed("metrics"):
        time.sleep(0.05)
        raise RuntimeError("x")
    assert 0.1 <= p.as_dict()["metrics"] < 5.0      # wall time: never less than the sleeps


def test_summed_adds_the_scenes_and_the_runs_own():
    a = {"references": 1.0, "metrics": 2.0}
    b = {"metrics": 0.5, "native renders": 3.0}
    own = {"load": 0.25, "pages": 1.0}
    assert summed(a, b, None, own) == {"load": 0.25, "references": 1.0, "native renders": 3.0, "metrics": 2.5,
                                       "pages": 1.0}
    names = [n for n, _ in RUN_PHASES]
    assert names.index("load") < names.index("references") < names.index("native renders") < names.index("pages")
