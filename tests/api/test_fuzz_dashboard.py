"""The dashboard's API holds its schema under fuzzing, logged in (tests/api/fuzz.py)."""

from __future__ import annotations

import schemathesis

from tests.api.fuzz import FUZZ, FuzzCase, Target, call

# Chosen on the lazy schema (see test_fuzz_participant.py). Logging out would end the
# fuzzer's own session, and the rest would be fuzzed as 401s.
experimenter = (
    schemathesis.pytest.from_fixture("fuzz_api")
    .include(path_regex="^/api/admin")
    .exclude(method="DELETE", path="/api/admin/session")
)


@experimenter.parametrize()
@FUZZ
def test_the_dashboard_api_holds_its_schema(case: FuzzCase, fuzz_target: Target) -> None:
    call(case, fuzz_target, fuzz_target.as_experimenter())
