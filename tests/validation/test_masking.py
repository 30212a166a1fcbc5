"""validation.masking: a password never leaves in a URL, a command line or a message; anything
without one is returned character for character."""
from __future__ import annotations

import pytest

from validation.masking import masked


@pytest.mark.parametrize("given, expected", [
    ("postgresql+psycopg://ci:s3cret@db.example:5432/phong", "postgresql+psycopg://ci:***@db.example:5432/phong"),
    ("postgresql://ci:s3cret@/phong?host=/run/pg", "postgresql://ci:***@/phong?host=%2Frun%2Fpg"),
    ("postgresql://ci@db/phong?password=s3cret&sslmode=require",
     "postgresql://ci@db/phong?password=***&sslmode=require"),
    ("postgresql://ci:p%40ss@db/phong", "postgresql://ci:***@db/phong"),
    ("--history=postgresql://ci:s3cret@db/phong", "--history=postgresql://ci:***@db/phong"),
    ("cannot reach postgresql://ci:s3cret@db/phong (timeout)", "cannot reach postgresql://ci:***@db/phong (timeout)"),
    ("host=db user=ci password=s3cret dbname=phong", "host=db user=ci password=*** dbname=phong"),
])
def test_a_password_is_masked(given, expected):
    assert masked(given) == expected


@pytest.mark.parametrize("given", [
    "postgresql://ci@/phong?host=/run/pg",        # no password: not re-rendered (SQLAlchemy would encode the /)
    "reports/history.sqlite", "tcp://127.0.0.1:8786", "--spp", "", "a:b@c",
])
def test_a_value_without_a_password_is_unchanged(given):
    assert masked(given) == given


def test_a_command_line_is_masked_argument_by_argument():
    argv = ["phong-validate", "run", "scenes", "--history", "postgresql://ci:s3cret@db/phong", "--spp", "64"]
    assert masked(argv) == ["phong-validate", "run", "scenes", "--history", "postgresql://ci:***@db/phong",
                            "--spp", "64"]
    assert masked(tuple(argv))[4] == "postgresql://ci:***@db/phong"
    assert masked(None) is None and masked(3) == 3
