"""The messages' JSON Schemas describe exactly the fields their dataclasses have, each with a unit or meaning."""

from __future__ import annotations

import dataclasses
import json

import pytest

from zswarm.protocol.messages import MESSAGE_TYPES
from zswarm.protocol.schemas import json_schema, json_schema_bytes, schema_name


@pytest.mark.parametrize("cls", list(MESSAGE_TYPES.values()), ids=lambda c: c.__name__)
def test_schema_matches_the_dataclass(cls) -> None:
    schema = json_schema(cls.__name__)
    fields = [f.name for f in dataclasses.fields(cls)]
    assert schema_name(cls.__name__) == schema["title"] == f"zswarm.{cls.__name__}"
    assert list(schema["properties"]) == fields and schema["required"] == fields
    assert all(p["description"] for p in schema["properties"].values())
    assert json.loads(json_schema_bytes(cls.__name__)) == schema
