"""parkact_cli: The parkact command: one module per verb, each parsing, calling a library and formatting."""
