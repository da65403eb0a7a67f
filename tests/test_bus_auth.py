"""Authenticated fleet messages: forged, stale, replayed and other-fleet messages are rejected."""

import json

import pytest

from fleetplan.bus import messages
from fleetplan.bus.auth import Rejected, Signer, Verifier, generate_key_file, load_key
from fleetplan.errors import UserError

KEY = bytes(range(32))


def test_signed_message_verifies_and_keeps_its_fields_readable():
    signer = Signer(KEY, "alpha", "dispatcher")
    payload = signer.sign(messages.command("ABORT"), t=100.0)
    msg = json.loads(payload)
    assert msg["command"] == "ABORT" and msg["schema"] == "fleetplan.cmd/1"
    got = Verifier(KEY, "alpha").verify(payload, now=100.5)
    assert got["auth"]["sender"] == "dispatcher"


def test_tampered_field_is_rejected():
    payload = Signer(KEY, "alpha", "dispatcher").sign(messages.command("HOLD"), t=0.0)
    forged = payload.replace(b'"HOLD"', b'"ABORT"')
    with pytest.raises(Rejected, match="bad mac"):
        Verifier(KEY, "alpha").verify(forged, now=0.0)


def test_message_without_auth_is_rejected():
    with pytest.raises(Rejected, match="unauthenticated"):
        Verifier(KEY, "alpha").verify(json.dumps(messages.command("ABORT")).encode(), now=0.0)


def test_other_fleets_key_is_rejected():
    payload = Signer(bytes(32), "alpha", "dispatcher").sign(messages.command("ABORT"), t=0.0)
    with pytest.raises(Rejected, match="bad mac"):
        Verifier(KEY, "alpha").verify(payload, now=0.0)


def test_other_fleet_name_with_same_key_is_rejected():
    payload = Signer(KEY, "bravo", "dispatcher").sign(messages.command("ABORT"), t=0.0)
    with pytest.raises(Rejected, match="other fleet"):
        Verifier(KEY, "alpha").verify(payload, now=0.0)


def test_replayed_message_is_rejected():
    payload = Signer(KEY, "alpha", "dispatcher").sign(messages.command("HOLD"), t=0.0)
    v = Verifier(KEY, "alpha")
    v.verify(payload, now=1.0)
    with pytest.raises(Rejected, match="replayed"):
        v.verify(payload, now=2.0)


def test_stale_message_is_rejected():
    payload = Signer(KEY, "alpha", "dispatcher").sign(messages.command("HOLD"), t=0.0)
    with pytest.raises(Rejected, match="stale"):
        Verifier(KEY, "alpha", max_age_s=30.0).verify(payload, now=31.0)


def test_sender_outside_the_allowed_set_is_rejected():
    payload = Signer(KEY, "alpha", "auv3").sign(messages.command("ABORT"), t=0.0)
    with pytest.raises(Rejected, match="not allowed"):
        Verifier(KEY, "alpha").verify(payload, now=0.0, senders={"dispatcher"})


def test_key_file_round_trips_and_is_private(tmp_path):
    path = tmp_path / "fleet.key"
    key = generate_key_file(path)
    assert load_key(path) == key
    assert path.stat().st_mode & 0o077 == 0


def test_bad_key_file_names_the_file(tmp_path):
    path = tmp_path / "fleet.key"
    path.write_text("not hex\n")
    with pytest.raises(UserError, match="fleet.key:1"):
        load_key(path)


def test_nav_message_validates_and_malformed_one_does_not():
    ok = messages.nav("auv1", 1.0, 2.0, 3.0, 4.0, 90.0, 1.5, "SURVEYING")
    assert messages.validate(ok)["name"] == "auv1"
    with pytest.raises(messages.BadMessage, match="north"):
        messages.validate({**ok, "north": "far"})
    with pytest.raises(messages.BadMessage, match="unknown schema"):
        messages.validate({"schema": "x/1"})


def test_out_of_order_messages_within_the_window_are_accepted_once():
    signer = Signer(KEY, "alpha", "auv1")
    first = signer.sign(messages.nav("auv1", 1.0, 0, 0, 1, 0, 1.0, "SURVEYING"), t=1.0)
    second = signer.sign(messages.nav("auv1", 1.1, 0, 0, 1, 0, 1.0, "SURVEYING"), t=1.1)
    v = Verifier(KEY, "alpha")
    v.verify(second, now=1.2)
    v.verify(first, now=1.2)          # delivered late by another subscription's thread
    with pytest.raises(Rejected, match="replayed"):
        v.verify(first, now=1.3)


def test_message_older_than_the_replay_window_is_rejected():
    signer = Signer(KEY, "alpha", "auv1")
    old = signer.sign(messages.command("HOLD"), t=0.0)
    v = Verifier(KEY, "alpha", window=4)
    for _ in range(5):
        v.verify(signer.sign(messages.command("HOLD"), t=0.0), now=0.0)
    with pytest.raises(Rejected, match="replayed"):
        v.verify(old, now=0.0)


def test_a_body_serialised_once_is_signed_afresh_on_each_delivery():
    from fleetplan.bus.auth import body_bytes

    signer = Signer(KEY, "alpha", "dispatcher")
    body = body_bytes({"schema": "fleetplan.mission/1", "vehicle": "auv1", "bhv": "x" * 100_000})
    v = Verifier(KEY, "alpha")
    first, second = signer.sign_body(body, t=1.0), signer.sign_body(body, t=2.0)
    assert v.verify(first, now=2.0)["auth"]["seq"] == 1
    assert v.verify(second, now=2.0)["auth"]["seq"] == 2
    assert json.loads(second)["bhv"] == "x" * 100_000          # readable without the key


def test_any_changed_byte_outside_the_mac_is_rejected():
    payload = Signer(KEY, "alpha", "dispatcher").sign(messages.command("HOLD", "auv2"), t=0.0)
    for forged in (payload.replace(b'"auv2"', b'"auv3"'), payload.replace(b'"seq":1', b'"seq":2'),
                   payload.replace(b'"t":0.0', b'"t":0.5'), payload.replace(b'{"schema"', b'{ "schema"')):
        assert forged != payload
        with pytest.raises(Rejected, match="bad mac"):
            Verifier(KEY, "alpha").verify(forged, now=0.0)


def test_mac_moved_inside_the_message_is_rejected():
    payload = Signer(KEY, "alpha", "dispatcher").sign(messages.command("HOLD"), t=0.0)
    msg = json.loads(payload)
    moved = json.dumps({"auth": msg["auth"], **{k: v for k, v in msg.items() if k != "auth"}}).encode()
    with pytest.raises(Rejected, match="unauthenticated"):
        Verifier(KEY, "alpha").verify(moved, now=0.0)
