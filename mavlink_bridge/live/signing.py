"""MAVLink 2 message signing: the key file, and switching signing on for a parser.

A key file holding exactly 64 hexadecimal characters (surrounding whitespace ignored) *is* the 32-byte
key. Any other text is a passphrase, and the key is its SHA-256, as MAVProxy's ``signing setup``
does, so the same passphrase works in both.
"""

from __future__ import annotations

import hashlib
import re
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["SigningPolicy", "key_from_text", "load_key_file", "enable_signing", "signing_counts"]

_HEX64 = re.compile(r"[0-9a-fA-F]{64}")
_EPOCH_2015_S = 1420070400  # MAVLink signing timestamps count 10 us units since 2015-01-01


def key_from_text(text: str) -> bytes:
    """The 32-byte signing key from a key file's text (see the module docstring)."""
    stripped = text.strip()
    if _HEX64.fullmatch(stripped):
        return bytes.fromhex(stripped)
    if not stripped:
        raise ValueError("signing key file is empty: expected 64 hex characters or a passphrase")
    return hashlib.sha256(stripped.encode("utf-8")).digest()


def load_key_file(path: str | Path) -> bytes:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read signing key file {path}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise ValueError(f"signing key file {path} is not text: expected 64 hex characters or a passphrase") from exc
    return key_from_text(text)


@dataclass(frozen=True)
class SigningPolicy:
    """``key``: 32 bytes or None (no signing). ``require``: drop unsigned and badly signed input."""

    key: bytes | None = None
    require: bool = False
    link_id: int = 0

    def __post_init__(self) -> None:
        if self.key is not None and len(self.key) != 32:
            raise ValueError(f"a MAVLink signing key is 32 bytes, got {len(self.key)}")
        if self.require and self.key is None:
            raise ValueError("--require-signing needs a key (--signing-key-file)")


def enable_signing(mav, policy: SigningPolicy) -> None:
    """Sign everything ``mav`` packs; accept unsigned input only when the policy does not require signing.

    Rejected messages come out of the parser as ``BAD_DATA`` ("Invalid signature"); the parser's
    ``signing`` counters say how many were unsigned and how many carried a bad signature.
    """
    if policy.key is None:
        return
    s = mav.signing
    s.secret_key = policy.key
    s.sign_outgoing = True
    s.link_id = policy.link_id
    s.timestamp = int((max(time.time(), _EPOCH_2015_S) - _EPOCH_2015_S) * 100_000)
    s.allow_unsigned_callback = None if policy.require else (lambda _mav, _msg_id: True)


def signing_counts(mav) -> dict[str, int]:
    s = mav.signing
    return {"bad_signature": int(s.badsig_count), "good_signature": int(s.goodsig_count),
            "unsigned_accepted": int(s.unsigned_count)}
