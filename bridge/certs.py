"""`frobot certs`: a development certificate set and the Zenoh configurations that use it.

Mutual TLS between every process and the router; every other process is a Zenoh *client* of
the router, so every message passes the router's access control, which gives each certificate
(its common name: `plant` or a role) exactly the operations of that part, per key and per
direction (docs/security.md):

- only `plant` serves configs (`config/*`), `info/plant` and the bridge's token (`bridge`), and
  publishes inputs (`in/*`);
- only role R declares `alive/R`, serves `info/R` and publishes `cmd/R`;
- role R receives only its own inputs, its config and the bridge's liveliness: it cannot read
  another role's messages. The plant (the hub) reads everything of every run.

Certificates name a part, not a run: a certificate of role R may act as R in any run on that
router. Made with the `cryptography` package (in memory, no temporary files): `ca/` holds the
CA's key (keep it there, it signs new certificates) and `ca.pem`; each part's folder (`router/`,
`plant/`, `motor/`, ...) holds what its host needs and nothing else: `ca.pem`, its key (0600),
its certificate and its `.json5`. For development and labs, not production.
"""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from frobot.controllers.roles import ROLES

KEY = ec.SECP256R1  # P-256 ECDSA: what rustls (Zenoh's TLS) takes, and small


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _san(host: str) -> x509.GeneralName:
    """An address is an IP SAN (IPv4 or IPv6, brackets allowed), anything else a DNS name."""
    try:
        return x509.IPAddress(ipaddress.ip_address(host.strip("[]")))
    except ValueError:
        return x509.DNSName(host)


def make_ca(*, days: int = 365, cn: str = "frobot-dev-ca") -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    key = ec.generate_private_key(KEY())
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(cn))
        .issuer_name(_name(cn))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=True,
                crl_sign=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    return key, cert


def make_certificate(
    ca_key, ca_cert: x509.Certificate, name: str, hosts: list[str], *, days: int = 365
) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A key and a certificate with common name `name`, valid for `localhost`, 127.0.0.1, ::1 and
    `hosts` (names or addresses), for both server and client authentication."""
    key = ec.generate_private_key(KEY())
    now = datetime.datetime.now(datetime.timezone.utc)
    sans = [_san(h) for h in dict.fromkeys([name, "localhost", "127.0.0.1", "::1", *hosts])]
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(name))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.SubjectAlternativeName(sans), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_encipherment=False,
                content_commitment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=False,
                crl_sign=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(
            x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False
        )
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    return key, cert


def write_key(path: Path, key) -> None:
    """The private key as PEM, created 0600 (never readable by others, not even for a moment)."""
    data = key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )
    if path.exists():
        path.unlink()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def write_cert(path: Path, cert: x509.Certificate) -> None:
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def _tls(folder: Path, name: str) -> dict:
    d = folder.resolve()
    return {
        "root_ca_certificate": str(d / "ca.pem"),
        "enable_mtls": True,
        "listen_private_key": str(d / f"{name}.key"),
        "listen_certificate": str(d / f"{name}.pem"),
        "connect_private_key": str(d / f"{name}.key"),
        "connect_certificate": str(d / f"{name}.pem"),
    }


def _rule(rid: str, flow: str, messages: list[str], keys: list[str]) -> dict:
    return {
        "id": rid,
        "permission": "allow",
        "flows": [flow],
        "messages": messages,
        "key_exprs": [f"frobot/*/{k}" for k in keys],
    }


def plant_rules() -> list[dict]:
    """What the plant (the bridge) may do (ingress: from it to the router) and receive (egress)."""
    return [
        _rule("plant_in_put", "ingress", ["put"], ["in/*"]),
        _rule("plant_in_sub", "ingress", ["declare_subscriber"], ["cmd/*"]),
        _rule("plant_in_serve", "ingress", ["declare_queryable", "reply"], ["config/*", "info/plant"]),
        _rule("plant_in_token", "ingress", ["liveliness_token"], ["bridge"]),
        _rule(
            "plant_in_watch", "ingress", ["declare_liveliness_subscriber", "liveliness_query"], ["alive/*", "bridge"]
        ),
        _rule("plant_in_query", "ingress", ["query"], ["info/*"]),
        _rule("plant_out_put", "egress", ["put"], ["cmd/*"]),
        _rule("plant_out_query", "egress", ["query"], ["config/*", "info/plant"]),
        _rule("plant_out_reply", "egress", ["reply"], ["info/*", "alive/*", "bridge"]),
        _rule("plant_out_token", "egress", ["liveliness_token"], ["alive/*", "bridge"]),
        _rule("plant_out_decl", "egress", ["declare_subscriber", "declare_queryable"], ["in/*", "info/*"]),
    ]


def role_rules(role: str) -> list[dict]:
    """What the controller of `role` may do and receive: its own keys only."""
    return [
        _rule(f"{role}_in_put", "ingress", ["put"], [f"cmd/{role}"]),
        _rule(f"{role}_in_sub", "ingress", ["declare_subscriber"], [f"in/{role}"]),
        _rule(f"{role}_in_serve", "ingress", ["declare_queryable", "reply"], [f"info/{role}"]),
        _rule(f"{role}_in_token", "ingress", ["liveliness_token"], [f"alive/{role}"]),
        _rule(f"{role}_in_query", "ingress", ["query"], [f"config/{role}"]),
        _rule(f"{role}_in_watch", "ingress", ["declare_liveliness_subscriber", "liveliness_query"], ["bridge"]),
        _rule(f"{role}_out_put", "egress", ["put"], [f"in/{role}"]),
        _rule(f"{role}_out_query", "egress", ["query"], [f"info/{role}"]),
        _rule(f"{role}_out_reply", "egress", ["reply"], [f"config/{role}", "bridge"]),
        _rule(f"{role}_out_token", "egress", ["liveliness_token"], ["bridge"]),
        _rule(
            f"{role}_out_decl", "egress", ["declare_subscriber", "declare_queryable"], [f"cmd/{role}", f"config/{role}"]
        ),
    ]


def access_control(roles: list[str]) -> dict:
    """The router's access control: deny by default, each certificate its own part's rules."""
    rules, subjects, policies = plant_rules(), [{"id": "plant", "cert_common_names": ["plant"]}], []
    policies.append({"id": "plant", "subjects": ["plant"], "rules": [r["id"] for r in rules]})
    for role in roles:
        own = role_rules(role)
        rules += own
        subjects.append({"id": role, "cert_common_names": [role]})
        policies.append({"id": role, "subjects": [role], "rules": [r["id"] for r in own]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def make_set(
    out: Path | str,
    *,
    router_listen: str,
    router_connect: str,
    hosts: list[str],
    days: int = 365,
    replace: bool = False,
) -> list[Path]:
    """The CA in `out/ca/`, and for the router, the plant and every role a folder with its key,
    certificate, `ca.pem` and Zenoh configuration: router.json5 (mutual TLS, access control),
    plant.json5 and <role>.json5 (clients of it). Returns the files written.

    An existing CA in `out` is kept (FileExistsError) unless `replace`: a new CA makes every
    certificate signed by the old one untrusted, on every host it was copied to."""
    out = Path(out)
    if (out / "ca" / "ca.key").exists() and not replace:
        raise FileExistsError(
            f"{out / 'ca' / 'ca.key'}: a CA is already there; replacing it makes every certificate "
            "it signed untrusted (use --force to replace it, or another --out)"
        )
    roles = list(ROLES)
    (out / "ca").mkdir(parents=True, exist_ok=True)
    ca_key, ca_cert = make_ca(days=days)
    write_key(out / "ca" / "ca.key", ca_key)
    write_cert(out / "ca" / "ca.pem", ca_cert)
    written = [out / "ca" / "ca.key", out / "ca" / "ca.pem"]
    # shared memory off, as in every configuration we write (frobot.controllers.net.config says why)
    for name in ["router", "plant", *roles]:
        folder = out / name
        folder.mkdir(exist_ok=True)
        key, cert = make_certificate(ca_key, ca_cert, name, hosts, days=days)
        write_key(folder / f"{name}.key", key)
        write_cert(folder / f"{name}.pem", cert)
        write_cert(folder / "ca.pem", ca_cert)
        if name == "router":
            conf = {
                "mode": "router",
                "listen": {"endpoints": [router_listen]},
                "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
                "transport": {"link": {"tls": _tls(folder, name)}, "shared_memory": {"enabled": False}},
                "access_control": access_control(roles),
            }
        else:
            # clients: every message goes through the router, where the access control is; peers
            # would find each other and talk directly, around it. A client gives up at once when
            # the router is not there yet: keep trying for 10 s
            conf = {
                "mode": "client",
                "connect": {"endpoints": [router_connect], "timeout_ms": 10000, "exit_on_failure": True},
                "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
                "transport": {"link": {"tls": _tls(folder, name)}, "shared_memory": {"enabled": False}},
            }
        (folder / f"{name}.json5").write_text(json.dumps(conf, indent=2) + "\n")
        written += [folder / f"{name}.key", folder / f"{name}.pem", folder / "ca.pem", folder / f"{name}.json5"]
    return written
