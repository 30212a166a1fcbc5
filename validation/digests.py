"""Digests of plain data: the one way the harness hashes a JSON value.

    json_digest(value) = SHA-256 (hex) of json.dumps(value, sort_keys=True)

It sits at the bottom of the harness (standard library only), so that a build's environment key
(validation.builds, which must not import the renderer) and a machine's key hash alike.
"""
from __future__ import annotations

import hashlib
import json

__all__ = ["json_digest"]


def json_digest(value) -> str:
    """SHA-256 (hex) of a JSON value as ``json.dumps(value, sort_keys=True)`` writes it: the key of
    plain data whose text is its identity (a machine's key, an environment's)."""
    return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()
