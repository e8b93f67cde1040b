"""The check of every decoded recording message against loomlab's own JSON schema.

A recording carries its schemas, but a damaged or hand-edited file can carry any: messages are
checked against the schemas shipped in ``trials/recording/schemas/`` (by the channel's schema
name), with :mod:`jsonschema`, before any code reads a field. A message of a schema loomlab does
not know is left as it is (it is never read by field).
"""

from __future__ import annotations

import json
from functools import cache
from typing import Any

from trials.recording.messages import SCHEMA_NAMES, schema_text


@cache
def _validator(name: str) -> Any:
    import jsonschema

    schema = json.loads(schema_text(name))
    cls = jsonschema.validators.validator_for(schema)
    return cls(schema)


def message_problem(schema: str, data: Any) -> str | None:
    """What is wrong with ``data`` as a message of ``schema`` (the field's JSON path and why),
    or ``None`` when it conforms (or ``schema`` is not one of loomlab's)."""
    if schema not in SCHEMA_NAMES:
        return None
    import jsonschema

    error = jsonschema.exceptions.best_match(_validator(schema).iter_errors(data))
    if error is None:
        return None
    reason = error.message if len(error.message) <= 200 else error.message[:197] + "..."
    return f"field {error.json_path}: {reason}"
