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

#: The largest camera a recording may describe (the camera file's limit, too).
MAX_CAMERA_PIXELS = 4096 * 4096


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
    if error is not None:
        reason = error.message if len(error.message) <= 200 else error.message[:197] + "..."
        return f"field {error.json_path}: {reason}"
    if schema == "loomlab.TrialMeta":
        for name, cam in data["cameras"].items():
            if cam["width"] * cam["height"] > MAX_CAMERA_PIXELS:
                return (f"field $.cameras.{name}: a {cam['width']}x{cam['height']} camera is "
                        f"over the limit of {MAX_CAMERA_PIXELS} pixels")
    return None
