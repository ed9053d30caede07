"""parkact_sim: The closed loop of the plant and controller cores without ROS: scenarios, the metrics, tuning, the fault judge, core benchmarks."""
