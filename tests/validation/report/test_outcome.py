"""validation/report/outcome.py: the exit status of ``phong-validate run`` from its scenes."""
from validation.report.outcome import exit_status, refused


def test_the_exit_status_is_1_where_a_scene_failed_a_refusal_was_accepted_or_a_task_raised():
    ok, failed = {"verdict": "pass"}, {"verdict": "fail"}
    assert exit_status([ok, {"verdict": "diverge"}], [{"passed": True}], []) == 0
    assert exit_status([ok, failed], [], []) == 1
    assert exit_status([ok], [{"passed": True}, {"passed": False}], []) == 1
    assert exit_status([ok], [], [{"name": "x", "error": "boom"}]) == 1
    assert exit_status([], [], []) == 0


def test_only_folders_with_a_refused_subfolder_have_refusals(tmp_path):
    (tmp_path / "a.toml").write_text("")
    assert refused([tmp_path, tmp_path / "a.toml", tmp_path / "missing"]) == []
