"""The harness's one Jinja environment and the JSON it puts inside <script> (validation.publish.html)."""
import json

import jinja2
import pytest

from validation.publish.html import environment, script_json
from validation.report import pages


def test_script_json_escapes_what_could_end_the_script_and_reads_back_the_same():
    data = {"b": "</script><!--a & b-->\u2028\u2029", "a": [1.5, None]}
    text = script_json(data)
    assert text == ('{"a": [1.5, null], "b": "\\u003c/script\\u003e\\u003c!--a \\u0026 b--\\u003e'
                    '\\u2028\\u2029"}')
    assert json.loads(text) == data
    # Markup: a template prints it as it is, not HTML-escaped a second time
    assert environment().from_string("{{ d | script_json }}").render(d={"x": "<"}) == '{"x": "\\u003c"}'


def test_the_environment_escapes_refuses_undefined_names_and_looks_in_the_folders_given(tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    for folder in (first, second):
        folder.mkdir()
        (folder / "page.html").write_text(f"{folder.name}: {{{{ x }}}} {{{{ 0.000123 | fmt }}}}")
    (second / "only.html").write_text("second only")
    env = environment(first, second)
    assert env.get_template("page.html").render(x='<a href="javascript:1">&') == \
        "first: &lt;a href=&#34;javascript:1&#34;&gt;&amp; 1.23e-04"
    assert env.get_template("only.html").render() == "second only"
    with pytest.raises(jinja2.UndefinedError, match="'x' is undefined"):
        env.get_template("page.html").render()


def test_an_environment_with_other_folders_leaves_the_reports_own_alone(tmp_path):
    (tmp_path / "mine.html").write_text("{% include 'style.css' %}")
    mine = pages.environment(tmp_path)
    assert "body" in mine.get_template("mine.html").render()        # the report's style sheet, found second
    with pytest.raises(jinja2.TemplateNotFound, match="mine.html"):
        pages.environment().get_template("mine.html")


def test_script_json_refuses_what_json_parse_would():
    with pytest.raises(ValueError, match="Out of range float values are not JSON compliant"):
        script_json({"x": float("nan")})
