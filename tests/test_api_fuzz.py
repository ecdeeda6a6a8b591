"""Property-based fuzzing of the API from its own OpenAPI schema (schemathesis: valid and invalid inputs).

Every operation but POST /api/fit (seconds per call; tested in test_api.py) and the tuning studies (minutes of
simulations per study; tested in test_api_tune.py) gets generated requests, positive
and negative. Checks: no 5xx ever, responses match their documented schemas, schema-invalid requests are
refused, and every 4xx is JSON whose message names each field it lists. Not checked: that every schema-valid
request is accepted, because rules the schema cannot state refuse some (min below max, plan rate under control
rate, a frame index past the source's count, a file that is no robot file); those answers are 4xx naming the
fields, which the checks above do verify. The session's pipeline is replaced by
one that returns the result computed for the reference config, so fuzzed configs (5,000 inducing points on a
0.005 rad grid) do not make the engine work for minutes; the API layer is what is under test here.
"""

from __future__ import annotations

import os
import tempfile
from collections import Counter

import pytest
import schemathesis
from api_support import sample_session
from hypothesis import HealthCheck, settings
from schemathesis.specs.openapi.checks import positive_data_acceptance

from app.rest.api import create_app

EXAMPLES = int(os.environ.get("VGNAV_FUZZ_EXAMPLES", "30"))   # per operation and phase: ~5,000 requests
TALLY: Counter[str] = Counter()


class _FixedPipeline:
    """Returns one precomputed result whatever the frame and config (fuzzing the API, not the engine)."""

    def __init__(self, result) -> None:
        self.result = result

    def run(self, frame, config=None):
        return self.result

    def clear(self) -> None:
        pass


# The OpenAPI document, read from an app whose routes are never called (the session is not needed for it);
# requests go to the real app of the fixture below. POST /api/live/connect is left out: it opens a connection to
# the URL it is given (tests/test_live_api.py covers it against loopback servers only).
schema = schemathesis.openapi.from_dict(
    create_app(None, data_dir=tempfile.mkdtemp(prefix="vgnav-fuzz-")).openapi()).exclude(path="/api/fit") \
    .exclude(path_regex="^/api/tune").exclude(path="/api/live/connect")


@pytest.fixture(scope="module")
def fuzz_app(tmp_path_factory: pytest.TempPathFactory):
    """The app over a session on the sample whose pipeline returns a fixed result."""
    session = sample_session(tmp_path_factory.mktemp("state"))
    session.wait(timeout=120)
    session._pipeline = _FixedPipeline(session.result)      # see the module docstring
    yield create_app(session, data_dir=tmp_path_factory.mktemp("data"), upload_limit_bytes=1 << 16,
                     allowed_hosts=("testserver", "localhost"))      # the ASGI test client's Host
    session.close()
    print(f"\nfuzzed {sum(TALLY.values())} requests: " + ", ".join(f"{k} {v}" for k, v in sorted(TALLY.items())))


@schemathesis.check
def refusals_name_their_fields(ctx, response, case) -> None:
    """A 4xx carries {"detail": non-empty, "errors": [...]} and the detail names every listed field."""
    if not 400 <= response.status_code < 500:
        return
    body = response.json()
    assert isinstance(body.get("detail"), str) and body["detail"], f"4xx without a detail: {body}"
    for error in body.get("errors", []):
        assert error["field"] in body["detail"] or error["field"] in error["message"], \
            f"{error['field']!r} not named in {body['detail']!r}"


@pytest.mark.slow
@schema.parametrize()
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
def test_api_never_fails_and_names_every_refusal(case, fuzz_app) -> None:
    response = case.call(app=fuzz_app)
    TALLY[f"{response.status_code // 100}xx"] += 1
    assert response.status_code < 500, f"{case.method} {case.path}: {response.status_code} {response.text[:300]}"
    case.validate_response(response, additional_checks=[refusals_name_their_fields],
                           excluded_checks=[positive_data_acceptance])
