"""Pure signing of webhook bodies: ``sha256=<hex HMAC-SHA256(secret, body)>`` (the GitHub convention)."""

from __future__ import annotations

import hashlib
import hmac

SIGNATURE_HEADER = "X-Laseralign-Signature"
DELIVERY_HEADER = "X-Laseralign-Delivery"
EVENT_HEADER = "X-Laseralign-Event"


def sign(body: bytes, secret: str) -> str:
    return "sha256=" + hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()


def verify(body: bytes, secret: str, signature: str | None) -> bool:
    """Constant-time check of a received signature header (for receivers, and the tests)."""
    return signature is not None and hmac.compare_digest(sign(body, secret), signature)
