"""The hash of a resolved config: one definition for run ids, sweep specs and exports."""

from __future__ import annotations

import hashlib
import json
from typing import Any

from pumactl.spec.schema import to_plain


def config_hash(instance: Any, length: int = 16) -> str:
    """SHA-256 of the canonical JSON of ``instance`` (a schema object or plain data),
    as ``length`` hex digits: the same resolved config always has the same hash."""
    text = json.dumps(to_plain(instance), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:length]
