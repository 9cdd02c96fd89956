"""schemathesis against the served OpenAPI schema: valid and invalid requests, zero 5xx.

Bounded: ``EXAMPLES`` cases per operation and mode, and ``BUDGET_S`` seconds in all.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import APIOperation, Case, GenerationMode
from schemathesis.core.result import Err

from .conftest import OPERATOR, LiveServer

EXAMPLES = 20
BUDGET_S = 45.0


def test_no_generated_request_gets_a_5xx(live_server: LiveServer) -> None:
    live_server.app.state.auth.throttle.max_failures = 10**6  # random log-in tokens: keep testing routes
    with live_server.client() as anon:
        raw = anon.get("/openapi.json").json()
    schema = schemathesis.openapi.from_dict(raw)
    headers = {"Authorization": f"Bearer {OPERATOR}"}
    start = time.monotonic()
    calls, server_errors = 0, []
    operations: list[APIOperation] = []
    for result in schema.get_all_operations():
        if isinstance(result, Err):  # the served schema must load whole
            raise result.err()
        operations.append(result.ok())
    assert len(operations) >= 18
    for operation in operations:
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
            if time.monotonic() - start > BUDGET_S:
                break

            @given(case=operation.as_strategy(generation_mode=mode))
            @settings(max_examples=EXAMPLES, deadline=None, database=None, phases=[Phase.generate],
                      suppress_health_check=list(HealthCheck))
            def check(case: Case) -> None:
                nonlocal calls
                if time.monotonic() - start > BUDGET_S:
                    return
                response = case.call(base_url=live_server.base_url, headers=headers, timeout=10)
                calls += 1
                if response.status_code >= 500:
                    server_errors.append(f"{case.method} {case.formatted_path} -> {response.status_code}")

            with contextlib.suppress(Unsatisfiable):  # no invalid input exists (an operation without parameters)
                check()
    print(f"schemathesis: {calls} requests over {len(operations)} operations in "
          f"{time.monotonic() - start:.1f} s, {len(server_errors)} x 5xx")
    assert calls >= 250
    assert server_errors == []
    assert live_server.loop.status()["t_s"] > 0


@pytest.fixture(autouse=True)
def _restore_throttle(live_server: LiveServer) -> Iterator[None]:
    yield
    live_server.app.state.auth.throttle.max_failures = live_server.app.state.settings.api.auth_max_failures
