"""Schemathesis hooks of `tests/schemathesis` (see main.rs for why each exists)."""

import os

import schemathesis

OWN_ACCOUNT_OPERATIONS = {("PATCH", "/users/{id}"), ("POST", "/users/{id}/password")}


@schemathesis.hook
def before_call(context, case, kwargs):
    # The fuzzing account must stay usable: its own role, disabled flag and password are
    # changed on a decoy admin instead (same code path, another row).
    own = os.environ["EXOARM_ST_USER_ID"]
    if (case.method.upper(), case.operation.path) in OWN_ACCOUNT_OPERATIONS:
        if case.path_parameters and case.path_parameters.get("id") == own:
            case.path_parameters["id"] = os.environ["EXOARM_ST_DECOY_ID"]
