"""parkact_common."""
