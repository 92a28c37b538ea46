"""Webhooks (issue 15): events from the live stream, signed POSTs with retries and a delivery log."""
