"""The one place that uses rclpy's private C extension (``parkact_ros.hot_path``): each call it
makes exists with the signature it uses, so an rclpy that changes them fails here, loudly."""
import inspect

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from std_msgs.msg import String

from parkact_ros import hot_path


def test_the_private_rclpy_calls_of_the_hot_path_exist():
    for dotted in hot_path.PRIVATE_API:
        owner, _, attr = dotted.partition(".")
        obj = getattr(_rclpy, owner)
        assert not attr or hasattr(obj, attr), f"rclpy's C extension lost {dotted}"


def test_a_message_is_waited_for_and_taken_through_them():
    rclpy.init()
    try:
        node = rclpy.create_node("hot_path_probe")
        got = []
        sub = node.create_subscription(String, "/hot_path_probe", got.append, 10)
        pub = node.create_publisher(String, "/hot_path_probe", 10)
        hp = hot_path.HotPath(node, housekeeping_s=0.001)
        hp.subscriptions = [sub]
        pub.publish(String(data="x"))
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        for _ in range(200):
            hp.spin(executor)
            if got:
                break
        assert [m.data for m in got] == ["x"]
        assert "take_message" in dir(sub.handle)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_no_other_module_imports_rclpy_impl():
    import pathlib
    root = pathlib.Path(inspect.getfile(hot_path)).resolve().parents[3]
    if not (root / "src").is_dir():                 # an installed copy: the source tree is elsewhere
        root = pathlib.Path(__file__).resolve().parents[1]
    users = [p for p in (root / "src").rglob("*.py") if "rclpy.impl" in p.read_text()]
    assert [p.name for p in users] == ["hot_path.py"], users
