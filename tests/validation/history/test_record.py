"""validation/history/record.py: following a render's ``same_as`` to the render with its image."""
from operator import itemgetter

from validation.history.record import Render, resolve_same_as


def _renders(*links: tuple[str, str | None]) -> dict:
    return {rid: Render(rid, "native", rid, 0.1, same_as=to, image=None if to else f"digest-{rid}")
            for rid, to in links}


def test_same_as_leads_to_the_render_with_the_image():
    renders = _renders(("6", "5"), ("5", "4"), ("4", None))
    assert resolve_same_as(renders, "6").image == "digest-4"
    assert resolve_same_as(renders, "4").id == "4"
    assert resolve_same_as(renders, None) is None and resolve_same_as(renders, "9") is None
    assert resolve_same_as(_renders(("6", "gone")), "6") is None


def test_a_cycle_of_same_as_ends_in_none_not_a_hang():
    assert resolve_same_as(_renders(("a", "b"), ("b", "a")), "a") is None
    assert resolve_same_as(_renders(("a", "a")), "a") is None


def test_rows_of_the_database_follow_the_same_chain():
    rows = {"7": {"same_as": "4"}, "4": {"same_as": None, "image_digest": "d4"}, "8": {"same_as": "8"}}
    assert resolve_same_as(rows, "7", itemgetter("same_as"))["image_digest"] == "d4"
    assert resolve_same_as(rows, "8", itemgetter("same_as")) is None
