"""Real Zenoh sessions on loopback: explicit endpoints, multicast scouting off."""

import socket
import threading
import time

from fleetplan.bus import keys, messages
from fleetplan.bus.auth import Signer, Verifier
from fleetplan.bus.session import open_session

KEY = bytes(range(32))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_signed_nav_report_crosses_loopback_and_verifies():
    ep = f"tcp/127.0.0.1:{free_port()}"
    got, done = [], threading.Event()
    with open_session(listen=[ep]) as a, open_session(connect=[ep]) as b:
        verifier = Verifier(KEY, "alpha")

        def on_nav(sample):
            got.append(verifier.verify(sample.payload.to_bytes(), now=10.0))
            done.set()

        sub = a.declare_subscriber(keys.all_vehicles("alpha", "nav"), on_nav)
        time.sleep(0.2)
        signer = Signer(KEY, "alpha", "auv1")
        deadline = time.monotonic() + 5
        while not done.is_set() and time.monotonic() < deadline:
            b.put(keys.vehicle("alpha", "auv1", "nav"),
                  signer.sign(messages.nav("auv1", 10.0, 1.0, 2.0, 3.0, 45.0, 1.4, "SURVEYING"), t=10.0))
            done.wait(0.1)
        sub.undeclare()
    assert got and got[0]["name"] == "auv1" and got[0]["depth"] == 3.0


def test_liveliness_token_loss_is_seen_by_the_other_peer():
    ep = f"tcp/127.0.0.1:{free_port()}"
    events, gone = [], threading.Event()
    with open_session(listen=[ep]) as a, open_session(connect=[ep]) as b:
        def on_alive(sample):
            events.append((keys.name_from_key(sample.key_expr), str(sample.kind)))
            if "DELETE" in str(sample.kind):
                gone.set()

        sub = a.liveliness().declare_subscriber(keys.alive("alpha"), on_alive, history=True)
        token = b.liveliness().declare_token(keys.alive("alpha", "auv2"))
        time.sleep(0.3)
        t0 = time.monotonic()
        token.undeclare()
        assert gone.wait(5.0)
        lag = time.monotonic() - t0
        sub.undeclare()
    assert ("auv2", "SampleKind.PUT") in events and lag < 5.0
