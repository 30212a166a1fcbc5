"""validation/clock.py: the time documents record."""
import datetime as dt
import re

from validation.clock import utc_now


def test_utc_now_is_iso_8601_to_the_second_in_utc():
    before = dt.datetime.now(dt.timezone.utc).replace(microsecond=0)
    text = utc_now()
    after = dt.datetime.now(dt.timezone.utc)
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00", text), text
    assert before <= dt.datetime.fromisoformat(text) <= after
