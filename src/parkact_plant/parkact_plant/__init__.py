"""parkact_plant."""
