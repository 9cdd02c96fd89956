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
from schemathesis.core.failures import Failure, FailureGroup
from schemathesis.core.result import Err
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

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


OWN_PREFIXES = ("/api/",)
OTHER_ROUTERS = ("/api/webrtc", "/api/replay")
"""Routes of other routers (WebRTC, replay, the /viz proxy) are not checked here yet."""


def test_every_answer_agrees_with_the_schema(live_server: LiveServer) -> None:
    """Issue 27 item 7: status codes, content types and bodies (errors as ``{"detail": str}``) are
    the documented ones, for valid and invalid requests."""
    live_server.app.state.auth.throttle.max_failures = 10**6
    with live_server.client() as anon:
        raw = anon.get("/openapi.json").json()
    schema = schemathesis.openapi.from_dict(raw)
    checks = [status_code_conformance, content_type_conformance, response_schema_conformance]
    headers = {"Authorization": f"Bearer {OPERATOR}"}
    start = time.monotonic()
    calls = 0
    mismatches: list[str] = []
    for result in schema.get_all_operations():
        if isinstance(result, Err):
            raise result.err()
        operation = result.ok()
        if not operation.path.startswith(OWN_PREFIXES) or operation.path.startswith(OTHER_ROUTERS):
            continue
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
            if time.monotonic() - start > BUDGET_S:
                break

            @given(case=operation.as_strategy(generation_mode=mode))
            @settings(max_examples=8, deadline=None, database=None, phases=[Phase.generate],
                      suppress_health_check=list(HealthCheck))
            def check(case: Case) -> None:
                nonlocal calls
                if time.monotonic() - start > BUDGET_S:
                    return
                response = case.call(base_url=live_server.base_url, headers=headers, timeout=10)
                calls += 1
                try:
                    case.validate_response(response, checks=checks)
                except (Failure, FailureGroup) as exc:  # collected, so one run names every mismatch
                    failures = exc.exceptions if isinstance(exc, FailureGroup) else (exc,)
                    mismatches.extend(f"{case.method} {case.formatted_path} -> {response.status_code}: "
                                      f"{getattr(f, 'title', type(f).__name__)}" for f in failures)

            with contextlib.suppress(Unsatisfiable):
                check()
    print(f"schema conformance: {calls} requests, {len(mismatches)} mismatches")
    assert calls >= 100
    assert mismatches == [], "\n".join(sorted(set(mismatches))[:20])


@pytest.fixture(autouse=True)
def _restore_throttle(live_server: LiveServer) -> Iterator[None]:
    yield
    live_server.app.state.auth.throttle.max_failures = live_server.app.state.settings.api.auth_max_failures
