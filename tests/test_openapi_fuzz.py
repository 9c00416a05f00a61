"""schemathesis against the service's own /openapi.json: no 5xx, and responses that match the schema."""

import os

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

from test_service import Server


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    from wheelplan.api.service import Limits

    srv = Server(db=str(tmp_path_factory.mktemp("fuzz") / "f.db"), workers=2,
                 limits=Limits(time_limit=0.5, map_cells=10_000, poses=5_000, queue=8))
    yield srv
    srv.stop()


def test_every_operation(live):
    from schemathesis.checks import not_a_server_error
    from schemathesis.specs.openapi.checks import (content_type_conformance, response_headers_conformance,
                                                   response_schema_conformance, status_code_conformance)

    # what the service promises: never a 5xx, and every response as its schema says; not that every
    # schema-valid request is accepted (a grid's data must have width x height values, which JSON Schema
    # cannot say, so such requests get a documented 422)
    checks = [not_a_server_error, status_code_conformance, content_type_conformance, response_schema_conformance,
              response_headers_conformance]
    schema = schemathesis.openapi.from_url(live.url + "/openapi.json")
    operations = [r.ok() for r in schema.get_all_operations()]
    assert len(operations) >= 15
    for op in operations:
        @given(case=op.as_strategy())
        @settings(max_examples=int(os.environ.get("WHEELPLAN_EXAMPLES", "12")), deadline=None,
                  suppress_health_check=list(HealthCheck), database=None)
        def run(case):
            case.call_and_validate(checks=checks)

        run()
