"""Access by role, default deny, over mutual TLS (``phasmid secure init DIR``, ``phasmid up --secure DIR``).

Three roles, each an identity: the common name of a client certificate signed by the folder's
own authority. The router admits only certificates of that authority (mutual TLS) and lets each
role do what ``ROLES`` says; anything else is denied.

- robot: the services and the launcher, everything.
- operator: what a viewer may, and command the robot (the ``OPERATOR_SOURCES`` command keys) and
  edit the world (``sim/world``).
- viewer: subscribe, query the processes' status and the run's configuration, watch liveliness.

ROS 2 (the ros2 node, docs/ros2.md): every role may see the ROS 2 graph and its topics (a ROS 2
client's own liveliness tokens and subscriptions, ``ros2 topic list``); only the operator may
publish ``/cmd_vel`` (``ROS2_CMD_VEL``), as a ``phasmid cmd``: the node commands as the source
``ros2``, at the priority of ``cli``.

A command's priority and longest hold belong to its source key (``control.priorities``,
``control.max_holds``), so the role bound to a source key here is bound to that priority and
hold: an operator commands as ``cli`` or ``gamepad`` (priority 20, at most 600 s and 60 s), never
as ``experiment`` (30).
"""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

ROOT = "phasmid"
OPERATOR_SOURCES = ("cli", "gamepad")
# what every role may receive from the router, and learn of (who subscribes, queries, is alive)
RECEIVE = ("put", "delete", "reply", "liveliness_token", "declare_subscriber", "declare_queryable")
WATCH = ("declare_subscriber", "declare_liveliness_subscriber", "liveliness_query")
# ROS 2 on the same bus (rmw_zenoh): the graph's tokens, and the topics of any domain (a first
# chunk that is the domain id), the robot's /cmd_vel in the root namespace or any other
ROS2_GRAPH = "@ros2_lv/**"
ROS2_TOPICS = "*/**"
ROS2_CMD_VEL = ("*/cmd_vel/geometry_msgs::msg::dds_::Twist_/*", "*/**/cmd_vel/geometry_msgs::msg::dds_::Twist_/*")


@dataclass(frozen=True)
class Grant:
    """Messages a role may send (ingress at the router) or be sent (egress), on key expressions."""

    flow: str  # "ingress" or "egress", as the router sees it
    messages: tuple[str, ...]
    key_exprs: tuple[str, ...]


ROS2_SEE = (Grant("ingress", (*WATCH, "liveliness_token"), (ROS2_GRAPH,)),
            Grant("ingress", ("declare_subscriber",), (ROS2_TOPICS,)),
            Grant("egress", RECEIVE, (ROS2_GRAPH, ROS2_TOPICS)))


ROLES: dict[str, tuple[Grant, ...]] = {
    "robot": (Grant("ingress", ("put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"), ("**",)),
              Grant("egress", ("put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                               "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"), ("**",))),
    "viewer": (Grant("ingress", WATCH, (f"{ROOT}/**",)),
               Grant("ingress", ("query",), (f"{ROOT}/*/status/**", f"{ROOT}/*/run/config")),
               Grant("egress", RECEIVE, (f"{ROOT}/**",)), *ROS2_SEE),
    "operator": (Grant("ingress", WATCH, (f"{ROOT}/**",)),
                 Grant("ingress", ("query",), (f"{ROOT}/*/status/**", f"{ROOT}/*/run/config", f"{ROOT}/*/sim/world")),
                 Grant("ingress", ("put",), tuple(f"{ROOT}/*/control/cmd/{s}" for s in OPERATOR_SOURCES)),
                 Grant("ingress", ("put",), ROS2_CMD_VEL),
                 Grant("egress", RECEIVE, (f"{ROOT}/**",)), *ROS2_SEE),
}


def access_control() -> dict:
    """zenoh's ``access_control`` section for ``ROLES``: default deny, one subject per role,
    matched by its certificate's common name."""
    rules, policies = [], []
    for role, grants in ROLES.items():
        ids = []
        for i, g in enumerate(grants):
            rule_id = f"{role}-{i}"
            rules.append({"id": rule_id, "permission": "allow", "flows": [g.flow], "messages": list(g.messages),
                          "key_exprs": list(g.key_exprs)})
            ids.append(rule_id)
        policies.append({"rules": ids, "subjects": [role]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": [{"id": role, "cert_common_names": [role]} for role in ROLES], "policies": policies}


@dataclass(frozen=True)
class SecureFolder:
    """The files ``phasmid secure init`` writes."""

    folder: Path

    @property
    def router(self) -> Path:
        return self.folder / "router.json5"

    def role(self, name: str) -> Path:
        """The zenoh configuration of a client of that role."""
        return self.folder / f"{name}.json5"

    def check(self) -> str:
        """Why the folder cannot be used ("" when it can)."""
        missing = [p.name for p in (self.router, *(self.role(r) for r in ROLES)) if not p.is_file()]
        return f"{self.folder} lacks {', '.join(missing)}: make it with phasmid secure init {self.folder}" if missing else ""


def _openssl(folder: Path, *args: str) -> None:
    r = subprocess.run(["openssl", *args], cwd=folder, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"openssl {' '.join(args[:2])} failed: {r.stderr.strip()}")


def certificate(folder: Path, name: str, common_name: str, ca: str = "ca", san: str = "", days: int = 365) -> None:
    """``name``.key and ``name``.pem, signed by ``ca``.key/.pem in ``folder``."""
    _openssl(folder, "req", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{name}.key", "-out", f"{name}.csr",
             "-subj", f"/CN={common_name}")
    ext = folder / f"{name}.ext"
    ext.write_text("basicConstraints=CA:FALSE\n" + (f"subjectAltName={san}\n" if san else ""))
    _openssl(folder, "x509", "-req", "-in", f"{name}.csr", "-CA", f"{ca}.pem", "-CAkey", f"{ca}.key",
             "-CAcreateserial", "-out", f"{name}.pem", "-days", str(days), "-extfile", ext.name)
    (folder / f"{name}.csr").unlink()
    ext.unlink()
    (folder / f"{name}.key").chmod(0o600)


def authority(folder: Path, name: str = "ca", common_name: str = "phasmid CA", days: int = 365) -> None:
    """A certificate authority: ``name``.key and ``name``.pem."""
    _openssl(folder, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{name}.key", "-out", f"{name}.pem",
             "-days", str(days), "-subj", f"/CN={common_name}")
    (folder / f"{name}.key").chmod(0o600)


def client_config(folder: Path, name: str, ca: str = "ca") -> dict:
    """A client's zenoh configuration: the authority to trust, and its own certificate."""
    return {"transport": {"link": {"tls": {
        "root_ca_certificate": str(folder / f"{ca}.pem"), "enable_mtls": True,
        "connect_private_key": str(folder / f"{name}.key"), "connect_certificate": str(folder / f"{name}.pem")}}}}


def init(folder: Path, addresses: list[str], days: int = 365) -> SecureFolder:
    """Make an authority, the router's certificate (valid for ``addresses``), one client
    certificate per role, and the zenoh configurations that use them."""
    folder.mkdir(parents=True, exist_ok=True)
    authority(folder, days=days)
    san = ",".join([*(f"IP:{a}" for a in addresses if a.replace(".", "").isdigit() or ":" in a),
                    *(f"DNS:{a}" for a in addresses if not (a.replace(".", "").isdigit() or ":" in a))])
    certificate(folder, "router", "router", san=san, days=days)
    for role in ROLES:
        certificate(folder, role, role, days=days)
        (folder / f"{role}.json5").write_text(json.dumps(client_config(folder, role), indent=2) + "\n")
    router = {"transport": {"link": {"tls": {
        "root_ca_certificate": str(folder / "ca.pem"), "enable_mtls": True,
        "listen_private_key": str(folder / "router.key"), "listen_certificate": str(folder / "router.pem")}}},
        "access_control": access_control()}
    (folder / "router.json5").write_text(json.dumps(router, indent=2) + "\n")
    return SecureFolder(folder)


def as_tls(endpoints: list[str]) -> list[str]:
    """The endpoints with tcp/ turned into tls/ (the same address and port)."""
    return [f"tls/{e[4:]}" if e.startswith("tcp/") else e for e in endpoints]
