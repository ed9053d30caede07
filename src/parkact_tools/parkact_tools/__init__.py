"""parkact_tools."""
