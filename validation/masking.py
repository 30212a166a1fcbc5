"""Secrets kept out of what the harness shows and records: the password of a database URL.

    masked("postgresql://ci:s3cret@db/phong")       # 'postgresql://ci:***@db/phong'
    masked(["run", "--history=postgresql://ci:s3cret@db/phong?password=s3cret"])
                                                     # ['run', '--history=postgresql://ci:***@db/phong?password=***']

:func:`masked` is the one way a URL, a command line or a message that may carry one is made fit to
write into a file (metrics.json's ``command``, a log), a table (the history's ``runs.command``),
stdout or stderr. A whole URL is rendered by SQLAlchemy with its password hidden
(``URL.render_as_string(hide_password=True)``); any ``password=VALUE`` (a URL's query parameter, a
libpq key) becomes ``password=***``, and so does the password of a URL inside a longer text. A value
that carries no password is returned as it was, character for character.
"""
from __future__ import annotations

import re

__all__ = ["masked", "MASK"]

MASK = "***"
#: ``password=VALUE`` (a query parameter or a libpq key word): VALUE ends at ``&``, a space or a quote
_PASSWORD_KEY = re.compile(r"(?i)(\bpassword=)[^&\s'\"]*")
#: the ``user:PASSWORD@`` of a URL inside a text
_USERINFO = re.compile(r"(://[^/\s:@?#]*:)[^\s@/?#]*@")


def _masked_text(text: str) -> str:
    if "://" in text and not any(c.isspace() for c in text):
        try:
            from sqlalchemy.engine import make_url
            url = make_url(text)
        except Exception:  # noqa: BLE001 - not a URL SQLAlchemy reads: masked as text below
            url = None
        if url is not None and url.password is not None:
            text = url.render_as_string(hide_password=True)
    text = _USERINFO.sub(rf"\g<1>{MASK}@", text)
    return _PASSWORD_KEY.sub(rf"\g<1>{MASK}", text)


def masked(value):
    """``value`` (a str, or a list / tuple of them: a command line) with every password replaced
    by ``***`` (module docstring); anything else is returned as it is."""
    if isinstance(value, (list, tuple)):
        return type(value)(masked(v) for v in value)
    if not isinstance(value, str):
        return value
    if value.startswith("-") and "=" in value:          # --history=URL: the value on its own
        option, given = value.split("=", 1)
        return f"{option}={_masked_text(given)}"
    return _masked_text(value)
