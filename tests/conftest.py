"""Every test run gets its own ROS_DOMAIN_ID and localhost-only discovery (set before rclpy
starts, inherited by the node processes), so parallel runs never cross-talk; and one BLAS
thread, as every parkact process has (``parkact_common.blas``: the suite's own identifications
beside a real-time stack would otherwise wait on a worker left on the stack's core)."""
import os
import random

if "PARKACT_TEST_DOMAIN_ID" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = os.environ["PARKACT_TEST_DOMAIN_ID"]
else:
    os.environ["ROS_DOMAIN_ID"] = str(random.Random(os.getpid() ^ int.from_bytes(os.urandom(4), "little")).randint(1, 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
os.environ.setdefault("RCUTILS_LOGGING_USE_STDOUT", "1")

from parkact_common.blas import one_blas_thread  # noqa: E402  (after the environment above)

one_blas_thread()
