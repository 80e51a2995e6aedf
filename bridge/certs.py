"""`frobot certs`: a development certificate set and the Zenoh configurations that use it.

Mutual TLS between every process and the router, and the router's access control: only the
plant (certificate common name `plant`) may publish inputs (`frobot/*/in/**`), and only the
controller of a role (common name = the role) may publish that role's commands
(`frobot/*/cmd/<role>`). Everyone with a certificate from this CA may declare subscribers,
queryables and liveliness tokens and receive what the router delivers. Made with openssl; for
development, not production (the CA key lies beside the certificates).
"""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

from frobot.controllers.roles import ROLES

DECLARE = ["declare_subscriber", "declare_queryable", "liveliness_token", "declare_liveliness_subscriber",
           "liveliness_query", "query", "reply"]


def _openssl(*args: str, cwd: Path) -> None:
    r = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"openssl {' '.join(args)} failed: {r.stderr.strip()}")


def make_certificates(out: Path, names: list[str], hosts: list[str], days: int = 365) -> None:
    """A CA, then for each name a key and a certificate (common name = the name) valid for the
    given host names and addresses, for both server and client authentication."""
    if shutil.which("openssl") is None:
        raise RuntimeError("openssl is needed (apt-get install openssl)")
    out.mkdir(parents=True, exist_ok=True)
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem",
             "-days", str(days), "-subj", "/CN=frobot-dev-ca", cwd=out)
    alt = ",".join(f"IP:{h}" if h.replace(".", "").isdigit() else f"DNS:{h}"
                   for h in dict.fromkeys(["localhost", "127.0.0.1", *hosts]))
    for name in names:
        (out / f"{name}.ext").write_text(
            f"subjectAltName=DNS:{name},{alt}\nbasicConstraints=CA:FALSE\n"
            "keyUsage=digitalSignature,keyEncipherment\nextendedKeyUsage=serverAuth,clientAuth\n")
        _openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{name}.key", "-out", f"{name}.csr",
                 "-subj", f"/CN={name}", cwd=out)
        _openssl("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
                 "-out", f"{name}.pem", "-days", str(days), "-extfile", f"{name}.ext", cwd=out)
        (out / f"{name}.csr").unlink()
        (out / f"{name}.ext").unlink()


def _tls(out: Path, name: str) -> dict:
    d = out.resolve()
    return {"root_ca_certificate": str(d / "ca.pem"), "enable_mtls": True,
            "listen_private_key": str(d / f"{name}.key"), "listen_certificate": str(d / f"{name}.pem"),
            "connect_private_key": str(d / f"{name}.key"), "connect_certificate": str(d / f"{name}.pem")}


def access_control(roles: list[str]) -> dict:
    rules = [{"id": "declare", "messages": DECLARE, "flows": ["ingress", "egress"], "permission": "allow",
              "key_exprs": ["frobot/**"]},
             {"id": "deliver", "messages": ["put", "delete"], "flows": ["egress"], "permission": "allow",
              "key_exprs": ["frobot/**"]},
             {"id": "plant_publishes", "messages": ["put", "delete"], "flows": ["ingress"], "permission": "allow",
              "key_exprs": ["frobot/*/in/**"]}]
    subjects = [{"id": "plant", "cert_common_names": ["plant"]}]
    policies = [{"rules": ["plant_publishes"], "subjects": ["plant"]}]
    for role in roles:
        rules.append({"id": f"{role}_publishes", "messages": ["put", "delete"], "flows": ["ingress"],
                      "permission": "allow", "key_exprs": [f"frobot/*/cmd/{role}"]})
        subjects.append({"id": role, "cert_common_names": [role]})
        policies.append({"rules": [f"{role}_publishes"], "subjects": [role]})
    policies.insert(0, {"rules": ["declare", "deliver"], "subjects": [s["id"] for s in subjects]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def make_set(out: Path | str, *, router_listen: str, router_connect: str, hosts: list[str]) -> list[Path]:
    """Certificates for the router, the plant and every role, and a Zenoh configuration each:
    router.json5 (mutual TLS, access control), plant.json5 and <role>.json5 (clients of it)."""
    out = Path(out)
    roles = list(ROLES)
    make_certificates(out, ["router", "plant", *roles], hosts)
    written = []
    router = {"mode": "router", "listen": {"endpoints": [router_listen]},
              "scouting": {"multicast": {"enabled": False}},
              "transport": {"link": {"tls": _tls(out, "router")}}, "access_control": access_control(roles)}
    (out / "router.json5").write_text(json.dumps(router, indent=2) + "\n")
    written.append(out / "router.json5")
    for name in ["plant", *roles]:
        # clients: every message goes through the router, where the access control is; peers
        # would find each other and talk directly, around it
        # a client gives up at once when the router is not there yet: keep trying for 10 s
        conf = {"mode": "client",
                "connect": {"endpoints": [router_connect], "timeout_ms": 10000, "exit_on_failure": True},
                "scouting": {"multicast": {"enabled": False}}, "transport": {"link": {"tls": _tls(out, name)}}}
        (out / f"{name}.json5").write_text(json.dumps(conf, indent=2) + "\n")
        written.append(out / f"{name}.json5")
    return written
