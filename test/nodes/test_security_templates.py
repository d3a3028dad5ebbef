"""
The SROS 2 policy and the DDS-Security permissions under config/sros2/, against the real node.

The SROS 2 tools and the DDS-Security schema files are not on the package index, so the files
are checked here for what they must say: well-formed, shaped as the policy format (0.2.0) and
the DDS-Security 1.1 permissions schema require (element order, required elements and
attributes), granting the monitor exactly the topics and services a running MonitorNode has, and
the parameter and reset services to the safety controller's enclave alone.
"""
import xml.etree.ElementTree as ET

import pytest

import rclpy
from nodeutil import CONFIG, MONITOR_YAML
from rosutil import ros_context, spin_until
from sea_diagnostics.io.topics import TOPICS
from sea_diagnostics.nodes.monitor_node import MonitorNode

POLICY = CONFIG / "sros2" / "sea_diagnostics_policy.xml"
PERMISSIONS = CONFIG / "sros2" / "sea_monitor_permissions.xml"
NODE = "sea_monitor"


def resolve(name: str) -> str:
    """Resolve a policy name as the monitor in namespace / does, without the leading /."""
    if name.startswith("~/"):
        return f"{NODE}/{name[2:]}"
    return name.lstrip("/")


def policy_profile(enclave: str):
    root = ET.parse(POLICY).getroot()
    assert root.tag == "policy" and root.get("version") == "0.2.0"
    (enc,) = [e for e in root.find("enclaves") if e.get("path") == enclave]
    (profile,) = enc.find("profiles")
    assert profile.tag == "profile" and profile.get("ns") == "/"
    return profile


def granted(profile, kind: str, rule: str) -> set:
    """Names in ``profile``'s ``kind`` (topics, services) lists allowed for ``rule``."""
    return {resolve(e.text) for lst in profile.findall(kind) if lst.get(rule) == "ALLOW"
            for e in lst}


@pytest.fixture(scope="module")
def monitor_graph():
    """Topics and services of a running monitor, as the ROS graph shows them."""
    with ros_context("--params-file", MONITOR_YAML) as (ctx, ex):
        node = MonitorNode(context=ctx)
        probe = rclpy.create_node("probe", context=ctx)
        for n in (node, probe):
            ex.add_node(n)
        try:
            def graph():
                return (probe.get_publisher_names_and_types_by_node(NODE, "/"),
                        probe.get_subscriber_names_and_types_by_node(NODE, "/"),
                        probe.get_service_names_and_types_by_node(NODE, "/"))
            assert spin_until(ex, lambda: all(graph()), 10.0)
            pubs, subs, srvs = ({name.lstrip("/") for name, _ in kind} for kind in graph())
            return pubs, subs, srvs
        finally:
            probe.destroy_node()
            node.destroy_node()


def test_the_policy_grants_the_monitor_what_it_uses(monitor_graph):
    pubs, subs, srvs = monitor_graph
    profile = policy_profile("/sea_diagnostics/monitor")
    assert profile.get("node") == NODE
    assert granted(profile, "topics", "subscribe") == subs == set(TOPICS)
    assert granted(profile, "topics", "publish") == pubs
    assert granted(profile, "services", "reply") == srvs
    assert f"{NODE}/reset_faults" in srvs and f"{NODE}/set_parameters" in srvs


def test_only_the_safety_controller_may_set_parameters_or_reset():
    root = ET.parse(POLICY).getroot()
    callers = {e.get("path") for e in root.find("enclaves")
               if {f"{NODE}/set_parameters", f"{NODE}/reset_faults"}
               & granted(e.find("profiles")[0], "services", "request")}
    assert callers == {"/sea_diagnostics/safety_controller"}
    driver = policy_profile("/sea_diagnostics/driver")
    assert set(TOPICS) <= granted(driver, "topics", "publish")


def test_the_permissions_follow_the_schema_and_match_the_policy(monitor_graph):
    pubs, subs, srvs = monitor_graph
    root = ET.parse(PERMISSIONS).getroot()
    assert root.tag == "dds" and [c.tag for c in root] == ["permissions"]
    (grant,) = root.find("permissions")
    assert grant.tag == "grant" and grant.get("name") == "/sea_diagnostics/monitor"
    # Grant: subject_name, validity, one or more allow_rule/deny_rule, default, in that order.
    tags = [c.tag for c in grant]
    assert tags[:2] == ["subject_name", "validity"] and tags[-1] == "default"
    assert set(tags[2:-1]) <= {"allow_rule", "deny_rule"} and len(tags) > 3
    assert grant.find("default").text == "DENY"
    assert [c.tag for c in grant.find("validity")] == ["not_before", "not_after"]
    (rule,) = grant.findall("allow_rule")
    # Rule: domains, then publish*, subscribe*, relay*, each with a topics list.
    order = [c.tag for c in rule]
    assert order[0] == "domains" and order == sorted(
        order, key=["domains", "publish", "subscribe", "relay"].index)
    assert all(int(i.text) >= 0 for i in rule.find("domains").findall("id"))

    def topics(kind):
        return {t.text for c in rule.findall(kind) for t in c.find("topics")}
    assert topics("publish") == {f"rt/{t}" for t in pubs} | {f"rr/{s}Reply" for s in srvs}
    assert topics("subscribe") == {f"rt/{t}" for t in subs} | {f"rq/{s}Request" for s in srvs}
