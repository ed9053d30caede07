"""parkact_selector."""
