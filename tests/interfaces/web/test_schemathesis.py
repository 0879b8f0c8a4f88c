"""Schemathesis over ``/openapi.json`` of a real server: no 5xx, and the answers are the
documented ones (status codes, schemas, content types), with a bounded number of examples."""

from __future__ import annotations

import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import positive_data_acceptance

from varauto.interfaces.web.background import BackgroundServer, free_port
from varauto.interfaces.web.config import ServerConfig

EXAMPLES = 30
"""Examples per operation (the test takes ~10 s; 300 per operation also found no failure)."""
SEMANTIC = {"POST /api/sessions/replay"}
"""Operations whose schema-valid bodies may still be refused with 422: a replay's settings
and journal must fit the map, which a schema cannot say. Every other check applies."""


def test_the_rest_api_never_answers_5xx_and_keeps_to_its_schema(room_map, tmp_path) -> None:
    config = ServerConfig(map=str(room_map), db=tmp_path / "s.sqlite", port=free_port(),
                          speed=16.0)
    with BackgroundServer(config) as server:
        schema = schemathesis.openapi.from_url(server.url + "openapi.json")
        operations = [result.ok() for result in schema.get_all_operations()]
        assert len(operations) >= 8
        for operation in operations:
            _fuzz(operation)


def _fuzz(operation) -> None:
    @given(case=operation.as_strategy())
    @settings(max_examples=EXAMPLES, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    def fuzz(case) -> None:
        skip = [positive_data_acceptance] if operation.label in SEMANTIC else []
        case.call_and_validate(excluded_checks=skip)

    fuzz()
