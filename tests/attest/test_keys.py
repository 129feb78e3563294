"""Ed25519 key files, key ids, the default key directory and the shipped example key."""

from __future__ import annotations

import hashlib
import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

import abfcert.attest.files as files
import abfcert.attest.keys as keys
from abfcert.attest import (
    EXAMPLE_KEY_ID,
    default_key_dir,
    example_public_key_path,
    generate_keypair,
    is_example_key,
    key_id,
    load_example_public_key,
    load_private_key,
    load_public_key,
)
from abfcert.errors import InputError

REPO = Path(__file__).resolve().parents[2]
EXAMPLE_PRIVATE = REPO / "certificates" / "keys" / "example-ed25519.key"
EXAMPLE_PUBLIC = REPO / "certificates" / "keys" / "example-ed25519.pub"

# RFC 8032 §7.1, test 1: the public key of the all-documented secret key.
RFC8032_PUBLIC = "d75a980182b10ab7d54bfed3c964073a0ee172f3daa62325af021a68f707511a"


@pytest.fixture
def umask(request: pytest.FixtureRequest) -> Iterator[int]:
    old = os.umask(request.param)
    try:
        yield request.param
    finally:
        os.umask(old)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("umask", [0o000, 0o022, 0o077], indirect=True)
def test_generated_private_key_is_0600(tmp_path: Path, umask: int) -> None:
    private, public = tmp_path / "new" / "k.key", tmp_path / "k.pub"
    keyid = generate_keypair(private, public)
    assert _mode(private) == 0o600
    assert _mode(private.parent) & 0o077 == 0
    assert _mode(public) == 0o644
    assert keyid == key_id(load_public_key(public))
    assert key_id(load_private_key(private).public_key()) == keyid


def test_generated_files_are_the_documented_pem_formats(tmp_path: Path) -> None:
    generate_keypair(tmp_path / "k.key", tmp_path / "k.pub")
    assert (tmp_path / "k.key").read_bytes().startswith(b"-----BEGIN PRIVATE KEY-----\n")
    assert (tmp_path / "k.pub").read_bytes().startswith(b"-----BEGIN PUBLIC KEY-----\n")


def test_key_id_is_sha256_of_raw_public_key() -> None:
    public = Ed25519PublicKey.from_public_bytes(bytes.fromhex(RFC8032_PUBLIC))
    expected = hashlib.sha256(bytes.fromhex(RFC8032_PUBLIC)).hexdigest()
    assert key_id(public) == expected
    assert len(expected) == 64 and expected == expected.lower()


def test_key_id_is_stable_across_encodings(tmp_path: Path) -> None:
    keyid = generate_keypair(tmp_path / "k.key", tmp_path / "k.pub")
    private = load_private_key(tmp_path / "k.key")
    der = private.public_key().public_bytes(
        serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo
    )
    public = serialization.load_der_public_key(der)
    assert isinstance(public, Ed25519PublicKey)
    assert key_id(public) == keyid == key_id(load_public_key(tmp_path / "k.pub"))


def test_two_keys_have_different_ids() -> None:
    a, b = Ed25519PrivateKey.generate(), Ed25519PrivateKey.generate()
    assert key_id(a.public_key()) != key_id(b.public_key())


@pytest.mark.parametrize("existing", ["k.key", "k.pub"])
def test_never_overwrites_by_default(tmp_path: Path, existing: str) -> None:
    (tmp_path / existing).write_bytes(b"precious")
    with pytest.raises(InputError, match="refusing to overwrite"):
        generate_keypair(tmp_path / "k.key", tmp_path / "k.pub")
    assert (tmp_path / existing).read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == [existing]


def test_overwrite_replaces_both(tmp_path: Path) -> None:
    first = generate_keypair(tmp_path / "k.key", tmp_path / "k.pub")
    second = generate_keypair(tmp_path / "k.key", tmp_path / "k.pub", overwrite=True)
    assert first != second
    assert key_id(load_public_key(tmp_path / "k.pub")) == second
    assert _mode(tmp_path / "k.key") == 0o600


def test_same_path_for_both_halves_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError):
        generate_keypair(tmp_path / "k", tmp_path / "k")


def test_failed_public_write_leaves_no_private_key(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = files.write_atomic

    def fail_public(path: Path, data: bytes, **kw: object) -> None:
        if Path(path).suffix == ".pub":
            raise InputError("disk full")
        real(path, data, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(keys, "write_atomic", fail_public)
    with pytest.raises(InputError, match="disk full"):
        generate_keypair(tmp_path / "k.key", tmp_path / "k.pub")
    assert list(tmp_path.iterdir()) == []


def _ec_pem(private: bool) -> bytes:
    key = ec.generate_private_key(ec.SECP256R1())
    if private:
        return key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    return key.public_key().public_bytes(
        serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo
    )


def _encrypted_pem() -> bytes:
    return Ed25519PrivateKey.generate().private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.BestAvailableEncryption(b"secret"),
    )


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"garbage",
        b"-----BEGIN PRIVATE KEY-----\nAAAA\n-----END PRIVATE KEY-----\n",
        _ec_pem(private=True),
        _encrypted_pem(),
        EXAMPLE_PUBLIC.read_bytes(),
        b"x" * 70_000,
    ],
    ids=["empty", "garbage", "bad pem", "ec key", "encrypted", "public key", "huge"],
)
def test_bad_private_key_files_are_input_errors(tmp_path: Path, content: bytes) -> None:
    (tmp_path / "k").write_bytes(content)
    with pytest.raises(InputError):
        load_private_key(tmp_path / "k")


@pytest.mark.parametrize(
    "content",
    [b"", b"garbage", _ec_pem(private=False), EXAMPLE_PRIVATE.read_bytes()],
    ids=["empty", "garbage", "ec key", "private key"],
)
def test_bad_public_key_files_are_input_errors(tmp_path: Path, content: bytes) -> None:
    (tmp_path / "k").write_bytes(content)
    with pytest.raises(InputError):
        load_public_key(tmp_path / "k")


def test_unreadable_key_paths_are_input_errors(tmp_path: Path) -> None:
    for load in (load_private_key, load_public_key):
        with pytest.raises(InputError, match="cannot read"):
            load(tmp_path / "missing")
        with pytest.raises(InputError, match="cannot read"):
            load(tmp_path)


def test_example_key_id_matches_the_shipped_file() -> None:
    assert key_id(load_public_key(EXAMPLE_PUBLIC)) == EXAMPLE_KEY_ID
    assert key_id(load_private_key(EXAMPLE_PRIVATE).public_key()) == EXAMPLE_KEY_ID
    assert EXAMPLE_KEY_ID in (EXAMPLE_PUBLIC.parent / "README.md").read_text()


def test_example_public_key_path_finds_the_shipped_file() -> None:
    assert example_public_key_path().read_bytes() == EXAMPLE_PUBLIC.read_bytes()
    assert key_id(load_example_public_key()) == EXAMPLE_KEY_ID


def test_package_data_copy_is_preferred(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    shipped = tmp_path / "example-ed25519.pub"
    shipped.write_bytes(EXAMPLE_PUBLIC.read_bytes())
    monkeypatch.setattr(keys, "_EXAMPLE_PUBLIC_CANDIDATES", (shipped, EXAMPLE_PUBLIC))
    assert example_public_key_path() == shipped


def test_a_substituted_example_key_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    generate_keypair(tmp_path / "k.key", tmp_path / "k.pub")
    monkeypatch.setattr(keys, "_EXAMPLE_PUBLIC_CANDIDATES", (tmp_path / "k.pub",))
    with pytest.raises(InputError, match="not the example key"):
        load_example_public_key()


def test_missing_example_key_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(keys, "_EXAMPLE_PUBLIC_CANDIDATES", (tmp_path / "none.pub",))
    with pytest.raises(InputError, match="missing"):
        example_public_key_path()


def test_is_example_key() -> None:
    assert is_example_key(EXAMPLE_KEY_ID)
    assert not is_example_key(key_id(Ed25519PrivateKey.generate().public_key()))
    assert not is_example_key(EXAMPLE_KEY_ID.upper())
    assert not is_example_key("")


def test_default_key_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    assert default_key_dir() == tmp_path / "xdg" / "abfcert" / "keys"
    monkeypatch.setenv("XDG_CONFIG_HOME", "relative/dir")
    assert default_key_dir() == tmp_path / "home" / ".config" / "abfcert" / "keys"
    monkeypatch.delenv("XDG_CONFIG_HOME")
    assert default_key_dir() == tmp_path / "home" / ".config" / "abfcert" / "keys"
