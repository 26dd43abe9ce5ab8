"""MAVLink 2 signing keys: from a value or a file (:func:`signing_key`, :func:`read_signing_key`), and
why a vehicle may be ignoring us because of signing (:func:`signing_problem`, from pymavlink's
counters). A key never appears in an error message."""
from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path
from typing import Any

#: Bytes of a MAVLink 2 signing key.
SIGNING_KEY_BYTES = 32


def _text_of(raw: bytes) -> str | None:
    """``raw`` as text if it is printable text (UTF-8; control characters only as surrounding white
    space), else None (binary)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return None
    return text if text.strip().isprintable() else None


def signing_key(value: str | bytes) -> bytes:
    """The 32-byte MAVLink 2 signing key of ``value``.

    ``value`` (text, or bytes that are printable UTF-8 text): 64 hex digits, or a passphrase whose
    SHA-256 is the key (what MAVProxy's ``signing setup PASSPHRASE`` and QGroundControl use); surrounding
    white space ignored. Bytes that are not printable text: the raw key, which must be 32 bytes. So a
    32-character passphrase is hashed like any other (a random raw key is printable text with a
    probability of about 1e-14). The key itself never appears in an error message.

    :raises ValueError: an empty value, or binary bytes that are not 32.
    """
    if isinstance(value, (bytes, bytearray)):
        raw = bytes(value)
        text = _text_of(raw)
        if text is None:
            if len(raw) == SIGNING_KEY_BYTES:
                return raw
            raise ValueError(f"a binary signing key must be {SIGNING_KEY_BYTES} bytes, got {len(raw)}")
        value = text
    text = value.strip()
    if not text:
        raise ValueError("the signing key is empty")
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


def read_signing_key(path: str | os.PathLike[str]) -> bytes:
    """The signing key in the file ``path`` (see :func:`signing_key`: printable text is 64 hex digits or a
    passphrase, surrounding white space ignored; anything else is the raw key, 32 bytes).

    :raises ValueError: the file cannot be read or is empty (the message names the file, never the key).
    """
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        raise ValueError(f"cannot read the signing key file {os.fspath(path)}: {err.strerror or err}") from None
    try:
        return signing_key(data)
    except ValueError as err:
        raise ValueError(f"signing key file {os.fspath(path)}: {err}") from None


def reject_unsigned(_mav: Any, _msg_id: int) -> bool:
    """pymavlink ``allow_unsigned_callback``: with a key, unsigned or badly signed messages are refused
    (counted in ``signing.reject_count``)."""
    return False


def signing_problem(link: Any) -> str | None:
    """Why the vehicle on ``link`` may be ignoring us because of MAVLink 2 signing, or None.

    From pymavlink's signing counters: the vehicle signs its messages and we have no key; or we
    have one and the vehicle's signatures fail against it; or we have one and the vehicle does not sign.
    """
    signing = getattr(getattr(link, "mav", None), "signing", None)
    if signing is None:
        return None
    if signing.secret_key is None:
        if signing.sig_count > 0:
            return ("the vehicle signs its messages (MAVLink 2 signing) and ignores our unsigned ones: "
                    "give the vehicle's signing key")
        return None
    if signing.badsig_count > 0 and signing.goodsig_count == 0:
        return (f"{signing.badsig_count} signed messages from the vehicle failed our signature check: "
                f"the signing key is not the vehicle's")
    if signing.reject_count > signing.badsig_count and signing.goodsig_count == 0:
        return ("the vehicle's messages are unsigned and we sign ours and accept only signed ones: "
                "the vehicle has no signing key (set one with SETUP_SIGNING) or we should not sign")
    return None
