"""Every test run gets its own ROS_DOMAIN_ID and localhost-only discovery (set before rclpy
starts, inherited by the node processes), so parallel runs never cross-talk."""
import os
import random

if "PARKACT_TEST_DOMAIN_ID" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = os.environ["PARKACT_TEST_DOMAIN_ID"]
else:
    os.environ["ROS_DOMAIN_ID"] = str(random.Random(os.getpid() ^ int.from_bytes(os.urandom(4), "little")).randint(1, 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
os.environ.setdefault("RCUTILS_LOGGING_USE_STDOUT", "1")
