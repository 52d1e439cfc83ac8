"""A finished run's record as the sweep's log writes it: compact JSON with its own
checksum (:mod:`pumactl.io.store` holds the log; the workers write the lines, so that the
parent of a large sweep only appends them)."""

from __future__ import annotations

import hashlib
import json


def checksum(record: dict) -> str:
    """The SHA-256 of a record's compact JSON (without its ``sha256`` key)."""
    return hashlib.sha256(json.dumps(record, separators=(",", ":")).encode()).hexdigest()


def record_line(record: dict) -> str:
    """A record as its log line: compact JSON (json's C encoder) with its own checksum
    appended as the last key, and a newline."""
    text = json.dumps(record, separators=(",", ":"))
    digest = hashlib.sha256(text.encode()).hexdigest()
    return f'{text[:-1]},"sha256":"{digest}"}}\n'
