"""Fast DDS as the parkact processes run it (``parkact_ros.node_main.use_parkact_middleware``):
UDP alone, the project's profile, and localhost discovery without shared memory. Each check
starts real participants in processes of their own."""
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from parkact_common.config import config_path
from parkact_ros.fastdds_profile import NS, ProfileError, localhost_udp_profile, udp_only_profile
from parkact_ros.node_main import GIVEN_RANGE_VAR

#: the Fast DDS variables a test sets itself
_DDS_VARS = ("FASTDDS_BUILTIN_TRANSPORTS", "FASTRTPS_DEFAULT_PROFILES_FILE", "ROS_AUTOMATIC_DISCOVERY_RANGE",
             "ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", GIVEN_RANGE_VAR)


def _env(**given):
    env = {k: v for k, v in os.environ.items() if k not in _DDS_VARS}
    env.update(given)
    return env


@pytest.mark.parametrize("given, expected", [(None, "UDPv4"), ("DEFAULT", "DEFAULT")])
def test_a_node_process_speaks_udp_unless_told_otherwise(given, expected):
    """Fast DDS's shared memory let reader processes coming, going or stopped hold the real-time
    plant's publish up: the nodes and the CLI take UDP and the project's Fast DDS profile however
    they were started; explicit values win."""
    env = _env()
    if given:
        env["FASTDDS_BUILTIN_TRANSPORTS"] = given
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = "/elsewhere.xml"
    code = ("import os\nfrom parkact_ros.node_main import use_parkact_middleware\nuse_parkact_middleware()\n"
            "print(os.environ['FASTDDS_BUILTIN_TRANSPORTS'], os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    transports, profiles = out.stdout.split()
    assert transports == expected
    assert profiles == ("/elsewhere.xml" if given else str(config_path("fastdds.xml")))


#: a participant that publishes (ours) or takes (an upstream tool's) /mw_probe for a while, then
#: prints what it saw and the shared-memory ports it mapped
_PARTICIPANT = r"""
import json, os, subprocess, sys, time
if sys.argv[1] == "ours":
    from parkact_ros.node_main import use_parkact_middleware
    use_parkact_middleware()
import rclpy
from std_msgs.msg import UInt32
rclpy.init()
node = rclpy.create_node("mw_probe_" + sys.argv[1])
got = []
if sys.argv[1] == "ours":
    pub = node.create_publisher(UInt32, "/mw_probe", 10)
else:
    node.create_subscription(UInt32, "/mw_probe", lambda m: got.append(m.data), 10)
end = time.monotonic() + float(sys.argv[2])
k = 0
while time.monotonic() < end and len(got) < 20:
    if sys.argv[1] == "ours":
        k += 1
        pub.publish(UInt32(data=k))
    rclpy.spin_once(node, timeout_sec=0.05)
ports = sorted({l.split()[-1] for l in open("/proc/self/maps") if "/dev/shm/fastrtps_port" in l})
buffers = []
if ss := os.environ.get("MW_SS"):
    lines = subprocess.run([ss, "-uampn"], capture_output=True, text=True).stdout.splitlines()
    for i, line in enumerate(lines[:-1]):
        if f"pid={os.getpid()}," in line and "skmem:(" in lines[i + 1]:
            rb = lines[i + 1].split("skmem:(")[1].split(",")[1]
            buffers.append(int(rb.lstrip("rb")))
print(json.dumps({"got": len(got), "shm_ports": ports, "receive_buffers": buffers,
                  "range": os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")}))
"""


def _run_pair(ours_env, tool_env, seconds=20.0):
    ss = shutil.which("ss") or ""
    ours = subprocess.Popen([sys.executable, "-c", _PARTICIPANT, "ours", str(seconds)], env={**ours_env, "MW_SS": ss},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    tool = subprocess.Popen([sys.executable, "-c", _PARTICIPANT, "tool", str(seconds)], env=tool_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    import json
    results = []
    for p in (tool, ours):
        out, err = p.communicate(timeout=seconds + 60)
        assert p.returncode == 0, err
        results.append(json.loads(out.strip().splitlines()[-1]))
    return results[1], results[0], bool(ss)


def test_localhost_discovery_runs_over_udp_alone_and_reaches_an_upstream_tool():
    """With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps brings Fast DDS's shared
    memory back (a port left empty by a crash hung every later participant on the machine) and
    208 KiB sockets. A parkact process given that range maps no shared-memory port, keeps the
    profile's 4 MiB receive buffers, and is still found by, and delivers to, an upstream tool
    run with the stock LOCALHOST settings (which does map shared memory: the premise)."""
    ours, tool, have_ss = _run_pair(_env(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"),
                                    _env(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", FASTDDS_BUILTIN_TRANSPORTS="DEFAULT"))
    assert tool["got"] >= 20, (ours, tool)
    assert tool["shm_ports"], "the upstream tool's LOCALHOST uses shared memory, as rmw sets it"
    assert ours["shm_ports"] == [], ours
    assert ours["range"] == "SYSTEM_DEFAULT"
    if have_ss:
        assert ours["receive_buffers"] and max(ours["receive_buffers"]) >= 4 * 1024 * 1024, ours


def test_the_localhost_profile_listens_to_no_multicast_and_keeps_the_buffers():
    """The localhost profile listens to no multicast (a participant elsewhere finds it only as a
    static peer), as rmw's LOCALHOST range does, and its UDP transport keeps the profile's
    socket buffers."""
    text = localhost_udp_profile(config_path("fastdds.xml"), ("192.0.2.7",))
    root = ET.fromstring(text)
    q = f"{{{NS}}}"
    builtin = root.find(f"{q}participant/{q}rtps/{q}builtin")
    assert builtin.find(f"{q}metatrafficMulticastLocatorList") is None
    assert len(builtin.findall(f"{q}metatrafficUnicastLocatorList/{q}locator")) == 1
    peers = [a.text for a in builtin.iter(f"{q}address")]
    assert peers == ["127.0.0.1", "192.0.2.7"]
    transport = root.find(f"{q}transport_descriptors/{q}transport_descriptor")
    assert transport.find(f"{q}receiveBufferSize").text == \
        ET.parse(config_path("fastdds.xml")).getroot().find(f"{q}participant/{q}rtps/{q}listenSocketBufferSize").text
    assert root.find(f"{q}participant/{q}rtps/{q}useBuiltinTransports").text == "false"


def test_a_profile_that_sets_its_own_discovery_locators_is_refused(tmp_path):
    base = config_path("fastdds.xml").read_text().replace(
        "<builtin>", "<builtin><initialPeersList><locator><udpv4><address>10.0.0.1</address></udpv4></locator></initialPeersList>")
    (tmp_path / "p.xml").write_text(base)
    with pytest.raises(ProfileError, match="initialPeersList"):
        localhost_udp_profile(tmp_path / "p.xml")
    assert "useBuiltinTransports" in udp_only_profile(tmp_path / "p.xml")


@pytest.mark.parametrize("given", [dict(FASTDDS_BUILTIN_TRANSPORTS="DEFAULT"),
                                   dict(FASTRTPS_DEFAULT_PROFILES_FILE="/elsewhere.xml")])
def test_the_user_s_own_transport_or_profile_keeps_rmw_s_localhost(given):
    code = ("import os\nfrom parkact_ros.node_main import use_parkact_middleware\nuse_parkact_middleware()\n"
            "print(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'], os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env=_env(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", **given))
    assert out.returncode == 0, out.stderr
    range_, profile = out.stdout.split()
    assert range_ == "LOCALHOST"
    assert profile == given.get("FASTRTPS_DEFAULT_PROFILES_FILE", str(config_path("fastdds.xml")))
