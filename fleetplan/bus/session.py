"""Zenoh sessions with explicit endpoints: multicast scouting off, nothing listens unless named."""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from fleetplan.errors import UserError


def check_endpoint(endpoint: str) -> str:
    """`tcp/HOST:PORT` (or udp/, tls/, quic/): Zenoh's locator syntax."""
    proto, _, rest = endpoint.partition("/")
    host, _, port = rest.rpartition(":")
    if proto not in ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream") or not host or not port.isdigit():
        raise UserError(f"'{endpoint}' is not a Zenoh endpoint like tcp/127.0.0.1:7447", key="endpoint")
    return endpoint


def make_config(*, mode: str = "peer", listen: list[str] = (), connect: list[str] = (),
                config_file: str | Path | None = None) -> zenoh.Config:
    """A Zenoh config: the user's file first (TLS, access control), then our explicit choices."""
    if config_file is not None:
        try:
            conf = zenoh.Config.from_file(str(config_file))
        except Exception as exc:  # zenoh raises its own error type for parse failures
            raise UserError(f"invalid Zenoh configuration: {exc}", path=config_file) from None
    else:
        conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false" if mode == "client" else "true")
    conf.insert_json5("listen/endpoints", json.dumps([check_endpoint(e) for e in listen]))
    conf.insert_json5("connect/endpoints", json.dumps([check_endpoint(e) for e in connect]))
    return conf


def open_session(**kwargs) -> zenoh.Session:
    return zenoh.open(make_config(**kwargs))
