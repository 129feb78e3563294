"""Ed25519 signing keys: generation, PEM files, key ids, and the shipped example key.

Files are PEM: the private key as unencrypted PKCS#8, the public key as SubjectPublicKeyInfo.
A key's id is the lowercase hex SHA-256 of its raw 32-byte public key, so the id depends on
the key alone, never on how its file is spelled.

The example key pair in ``certificates/keys/`` is deliberately public: anyone can regenerate
the shipped example certificates with it. A signature by it proves the certificate is intact,
not who made it; :func:`is_example_key` lets callers say so.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path

from cryptography.exceptions import UnsupportedAlgorithm
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from abfcert.attest.files import write_atomic
from abfcert.errors import InputError

EXAMPLE_KEY_ID = "85978ba86120c4dbc63d6a392f3dd884310865302982561824705c896ef16bd1"
"""Key id of the shipped, deliberately public example key (a test checks it against the file)."""

EXAMPLE_KEY_NAME = "example-ed25519"

_MAX_KEY_FILE_BYTES = 64 * 1024
_PACKAGE = Path(__file__).resolve().parents[1]
_EXAMPLE_PUBLIC_CANDIDATES = (
    _PACKAGE / "_shipped" / "keys" / f"{EXAMPLE_KEY_NAME}.pub",
    _PACKAGE.parent / "certificates" / "keys" / f"{EXAMPLE_KEY_NAME}.pub",
)


def key_id(public_key: Ed25519PublicKey) -> str:
    """Lowercase hex SHA-256 of the raw 32-byte Ed25519 public key."""
    raw = public_key.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    return hashlib.sha256(raw).hexdigest()


def is_example_key(keyid: str) -> bool:
    """Whether ``keyid`` is the id of the shipped, deliberately public example key."""
    return keyid == EXAMPLE_KEY_ID


def generate_keypair(
    private_path: str | os.PathLike[str],
    public_path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
) -> str:
    """Write a new Ed25519 key pair and return its key id.

    The private key file is created atomically with mode 0600 (its directory, if new, 0700);
    an existing file at either path is an :class:`InputError` unless ``overwrite=True``.
    """
    private, public = Path(private_path), Path(public_path)
    if private.resolve() == public.resolve():
        raise InputError("private and public key paths must differ")
    if not overwrite:
        for path in (private, public):
            if path.exists():
                raise InputError(f"refusing to overwrite existing key file {path}")
    key = Ed25519PrivateKey.generate()
    _make_parent(private, 0o700)
    _make_parent(public, 0o755)
    write_atomic(private, private_pem(key), mode=0o600, overwrite=overwrite)
    try:
        write_atomic(public, public_pem(key.public_key()), mode=0o644, overwrite=overwrite)
    except BaseException:
        if not overwrite:
            # Leave no private key whose public half was never written.
            with contextlib.suppress(OSError):
                private.unlink()
        raise
    return key_id(key.public_key())


def private_pem(key: Ed25519PrivateKey) -> bytes:
    """The private key as unencrypted PKCS#8 PEM."""
    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )


def public_pem(key: Ed25519PublicKey) -> bytes:
    """The public key as SubjectPublicKeyInfo PEM."""
    return key.public_bytes(
        serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo
    )


def load_private_key(path: str | os.PathLike[str]) -> Ed25519PrivateKey:
    """Read an unencrypted PKCS#8 PEM Ed25519 private key; :class:`InputError` otherwise."""
    data = _read_key_file(Path(path), "private")
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except (ValueError, TypeError, UnsupportedAlgorithm) as exc:
        raise InputError(f"{path}: not a readable unencrypted PEM private key") from exc
    if not isinstance(key, Ed25519PrivateKey):
        raise InputError(f"{path}: is a {_algorithm(key)} key; abfcert signs with Ed25519")
    return key


def load_public_key(path: str | os.PathLike[str]) -> Ed25519PublicKey:
    """Read a SubjectPublicKeyInfo PEM Ed25519 public key; :class:`InputError` otherwise."""
    data = _read_key_file(Path(path), "public")
    try:
        key = serialization.load_pem_public_key(data)
    except (ValueError, TypeError, UnsupportedAlgorithm) as exc:
        raise InputError(f"{path}: not a readable PEM public key") from exc
    if not isinstance(key, Ed25519PublicKey):
        raise InputError(f"{path}: is a {_algorithm(key)} key; abfcert verifies Ed25519")
    return key


def default_key_dir() -> Path:
    """``$XDG_CONFIG_HOME/abfcert/keys``, or ``~/.config/abfcert/keys`` when that is unset.

    A relative ``XDG_CONFIG_HOME`` is ignored, as the XDG base directory specification says.
    """
    base = os.environ.get("XDG_CONFIG_HOME", "")
    config = Path(base) if base and Path(base).is_absolute() else Path.home() / ".config"
    return config / "abfcert" / "keys"


def example_public_key_path() -> Path:
    """The shipped example public key: package data in a wheel, else the repository's copy."""
    for path in _EXAMPLE_PUBLIC_CANDIDATES:
        if path.is_file():
            return path
    raise InputError(
        f"the example public key {EXAMPLE_KEY_NAME}.pub is missing from this installation"
    )


def example_private_key_path() -> Path:
    """The shipped example private key (deliberately public: it signs the shipped examples)."""
    for path in _EXAMPLE_PUBLIC_CANDIDATES:
        key = path.with_suffix(".key")
        if key.is_file():
            return key
    raise InputError(
        f"the example private key {EXAMPLE_KEY_NAME}.key is missing from this installation"
    )


def load_example_public_key() -> Ed25519PublicKey:
    """The shipped example public key, refused unless its id is :data:`EXAMPLE_KEY_ID`."""
    path = example_public_key_path()
    key = load_public_key(path)
    if key_id(key) != EXAMPLE_KEY_ID:
        raise InputError(f"{path}: this is not the example key (its id is not EXAMPLE_KEY_ID)")
    return key


def _make_parent(path: Path, mode: int) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True, mode=mode)
    except OSError as exc:
        raise InputError(f"cannot create directory {path.parent}: {exc.strerror or exc}") from exc


def _read_key_file(path: Path, kind: str) -> bytes:
    try:
        with path.open("rb") as handle:
            data = handle.read(_MAX_KEY_FILE_BYTES + 1)
    except OSError as exc:
        raise InputError(f"cannot read {kind} key file {path}: {exc.strerror or exc}") from exc
    if len(data) > _MAX_KEY_FILE_BYTES:
        raise InputError(f"{path}: too large to be a {kind} key file")
    return data


def _algorithm(key: object) -> str:
    return type(key).__name__.removeprefix("_").replace("PrivateKey", "").replace("PublicKey", "")
