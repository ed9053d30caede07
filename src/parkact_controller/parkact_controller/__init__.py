"""parkact_controller."""
