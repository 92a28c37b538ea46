"""The exported OpenAPI document in api_schema/ is the one the service serves."""

from backend.cli.openapi import OPENAPI_PATH, openapi_text


def test_exported_openapi_is_not_stale():
    assert OPENAPI_PATH.exists(), "run `laseralign openapi` to export api_schema/openapi.json"
    assert OPENAPI_PATH.read_text() == openapi_text(), "api_schema/openapi.json is stale: run `laseralign openapi`"
