"""parkact_bringup: The stack launcher (managed nodes), scenario runner over DDS, fault matrix and soak over DDS, two-host deployment, stack benchmarks."""
