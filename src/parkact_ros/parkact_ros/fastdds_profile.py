"""Fast DDS participant profiles made from ``config/fastdds.xml``: UDP as the only transport
(no ROS here; the XML is Fast DDS's own profile format).

Two uses:

- **localhost discovery over UDP alone** (:func:`localhost_udp_profile`). With
  ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps (Jazzy,
  ``rmw_fastrtps_shared_cpp/src/participant.cpp``) replaces the transports of the profile with
  its own, shared memory plus a UDPv4 transport with default socket buffers, and drops the
  multicast discovery locators for initial peers on 127.0.0.1. This profile does the same
  discovery job itself, for a participant made with the ``SYSTEM_DEFAULT`` range (where rmw
  leaves the profile alone): no multicast listening locator, initial peers 127.0.0.1 (and the
  ``ROS_STATIC_PEERS``) over the same 32 participant ports rmw uses, a UDPv4 transport with the
  profile's socket buffers, and no shared memory.
- **two hosts on one machine** (:func:`udp_only_profile`, :mod:`parkact_bringup.netns`): shared
  memory would bypass the link between two network namespaces of one kernel.

A user transport does not take the participant's ``listenSocketBufferSize`` and
``sendSocketBufferSize`` (Fast DDS applies those to its built-in transports only), so the UDP
transport made here carries them itself: with the LOCALHOST range the sockets had 208 KiB,
not the profile's 4 MiB (``ss -uampn``: ``rb212992``).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

#: Fast DDS's XML namespace
NS = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"
#: the transport's id in the profile
TRANSPORT_ID = "parkact_udp"
#: rmw_fastrtps's ``maxInitialPeersRange`` for the LOCALHOST range: the participants of a domain
#: on one host that discovery reaches (Fast DDS's own default is 4)
LOCALHOST_PEERS_RANGE = 32


class ProfileError(ValueError):
    """The base profile has no default participant profile to add a transport to."""


def _q(tag: str) -> str:
    return f"{{{NS}}}{tag}"


def _child(parent: ET.Element, tag: str) -> ET.Element:
    found = parent.find(_q(tag))
    return found if found is not None else ET.SubElement(parent, _q(tag))


def _udp_only(base: Path, peers_range: int | None) -> tuple[ET.ElementTree, ET.Element]:
    tree = ET.parse(base)
    root = tree.getroot()
    rtps = None
    for p in root.findall(_q("participant")):
        if p.get("is_default_profile") == "true":
            rtps = p.find(_q("rtps"))
    if rtps is None:
        raise ProfileError(f"{base}: no default participant profile with <rtps> to add UDP to")
    descriptor = ET.Element(_q("transport_descriptor"))
    ET.SubElement(descriptor, _q("transport_id")).text = TRANSPORT_ID
    ET.SubElement(descriptor, _q("type")).text = "UDPv4"
    for participant_tag, transport_tag in (("sendSocketBufferSize", "sendBufferSize"),
                                           ("listenSocketBufferSize", "receiveBufferSize")):
        size = rtps.find(_q(participant_tag))
        if size is not None:
            ET.SubElement(descriptor, _q(transport_tag)).text = size.text
    if peers_range is not None:
        ET.SubElement(descriptor, _q("maxInitialPeersRange")).text = str(peers_range)
    # first in the file: Fast DDS reads it in order, and a participant naming a descriptor not yet
    # read (appended after it) fell back to the built-in transport, its sockets at 208 KiB
    root.insert(0, ET.Element(_q("transport_descriptors")))
    root[0].append(descriptor)
    ET.SubElement(_child(rtps, "userTransports"), _q("transport_id")).text = TRANSPORT_ID
    ET.SubElement(rtps, _q("useBuiltinTransports")).text = "false"
    return tree, rtps


def _text(tree: ET.ElementTree, why: str) -> str:
    ET.register_namespace("", NS)
    ET.indent(tree)
    return (f'<?xml version="1.0" encoding="UTF-8" ?>\n<!-- {why} -->\n'
            + ET.tostring(tree.getroot(), encoding="unicode") + "\n")


def udp_only_profile(base: Path) -> str:
    """``base`` (a Fast DDS profiles file) with UDPv4 as its default participant's only
    transport, carrying the participant's socket buffer sizes."""
    tree, _ = _udp_only(base, None)
    return _text(tree, f"made from {base} by parkact_ros.fastdds_profile.udp_only_profile")


def localhost_udp_profile(base: Path, static_peers: tuple[str, ...] = ()) -> str:
    """``base`` with the discovery of rmw_fastrtps's LOCALHOST range over UDP alone (see the
    module's docstring); ``static_peers`` are IPv4 addresses also reached by discovery."""
    tree, rtps = _udp_only(base, LOCALHOST_PEERS_RANGE)
    builtin = _child(rtps, "builtin")
    for tag in ("metatrafficUnicastLocatorList", "metatrafficMulticastLocatorList", "initialPeersList"):
        if builtin.find(_q(tag)) is not None:
            raise ProfileError(f"{base}: its own <{tag}> would be overridden by the localhost discovery")
    # a unicast listening locator (any address, the port of the participant id) makes Fast DDS
    # leave out the default multicast one, as rmw's LOCALHOST case does
    unicast = ET.SubElement(builtin, _q("metatrafficUnicastLocatorList"))
    ET.SubElement(ET.SubElement(unicast, _q("locator")), _q("udpv4"))
    peers = ET.SubElement(builtin, _q("initialPeersList"))
    for address in ("127.0.0.1", *static_peers):
        udp = ET.SubElement(ET.SubElement(peers, _q("locator")), _q("udpv4"))
        ET.SubElement(udp, _q("address")).text = address
    return _text(tree, f"made from {base} by parkact_ros.fastdds_profile.localhost_udp_profile")
