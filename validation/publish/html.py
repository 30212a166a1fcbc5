"""HTML pages as the harness writes them: the one Jinja environment every page is made in, and
JSON that a page carries inside a ``<script>`` element.

    env = environment(TEMPLATES, OTHER_TEMPLATES)     # templates looked up in that order
    env.get_template("page.html").render(doc=doc)
    <script type="application/json" id="data">{{ data | script_json }}</script>

Every value a template prints is HTML-escaped unless code marked it safe (Markup), so no string
of the data (a scene description, a commit subject, a note) becomes markup.
"""
from __future__ import annotations

import json
from pathlib import Path

import jinja2
from markupsafe import Markup

from validation.publish import numbers

__all__ = ["environment", "script_json"]

# Inside <script> the HTML parser looks for "</script" and "<!--" before JavaScript sees a byte:
# written as \u escapes (which JSON.parse and JavaScript read back as the same characters), no
# string can end the element, open a comment or start markup there; & goes too, so the text never
# holds an entity. U+2028 / U+2029 end a line in older JavaScript string literals.
_SCRIPT_ESCAPES = {ord("<"): "\\u003c", ord(">"): "\\u003e", ord("&"): "\\u0026",
                   0x2028: "\\u2028", 0x2029: "\\u2029"}


def script_json(data) -> Markup:
    """``data`` as JSON (keys sorted) that is safe anywhere inside a ``<script>`` element: <, >, &,
    U+2028 and U+2029 as \\u escapes. NaN or an infinity is a ValueError (JSON.parse would refuse
    the page's data): the caller writes them as null first."""
    return Markup(json.dumps(data, sort_keys=True, allow_nan=False).translate(_SCRIPT_ESCAPES))


class _CompiledTemplates(jinja2.BytecodeCache):
    """The templates this process has compiled, kept in memory: Jinja keys each by the template's
    file and checks it against the source's checksum, so an edited template compiles again. Every
    page of a run (and every run of a test session) otherwise compiles the same templates anew,
    about 0.1 s each."""

    def __init__(self):
        self._code: dict[str, bytes] = {}

    def load_bytecode(self, bucket) -> None:
        code = self._code.get(bucket.key)
        if code is not None:
            bucket.bytecode_from_string(code)

    def dump_bytecode(self, bucket) -> None:
        self._code[bucket.key] = bucket.bytecode_to_string()


_COMPILED = _CompiledTemplates()


def environment(*folders: Path | str) -> jinja2.Environment:
    """The Jinja environment of the harness's pages: templates looked up in ``folders`` in that
    order; autoescape on; an undefined name an error (a template never prints a blank for a key it
    got wrong); block tags leave no blank lines; the number filters of validation.publish.numbers
    (``fmt``, ``ms``, ``pct``) and ``script_json``. A caller adds its own filters to the
    environment it got: each call makes a new one, shared with no other page."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader([str(f) for f in folders]), autoescape=True,
                             trim_blocks=True, lstrip_blocks=True, undefined=jinja2.StrictUndefined,
                             bytecode_cache=_COMPILED)
    env.filters.update(fmt=numbers.number, ms=numbers.duration, pct=numbers.percent, script_json=script_json)
    return env
