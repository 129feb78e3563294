"""What the report says about the certificate's signature."""

from __future__ import annotations

from dataclasses import dataclass

from abfcert.attest import Verified

EXAMPLE_KEY_NOTICE = (
    "Signed with the deliberately public example key (certificates/keys/): the signature "
    "proves the file is intact, not who issued it."
)


@dataclass(frozen=True)
class SignatureInfo:
    """The signature status as the caller established it (the report checks nothing itself).

    ``status`` is a short sentence ("valid Ed25519 signature over the DSSE envelope"),
    ``trusted`` says whether the key was among the caller's trusted keys, ``example_key``
    flags the shipped public example key, ``verified`` is false when the signature could not
    be checked (no public key for it).
    """

    status: str
    keyid: str
    trusted: bool
    example_key: bool
    verified: bool = True

    @staticmethod
    def from_verified(v: Verified) -> SignatureInfo:
        """The info for an envelope that :func:`abfcert.attest.verify` accepted."""
        return SignatureInfo(
            status="valid Ed25519 signature over the DSSE envelope (exact payload bytes)",
            keyid=v.keyid,
            trusted=v.key_trusted,
            example_key=v.is_example_key,
        )

    @property
    def notice(self) -> str | None:
        """The example-key notice, when it applies."""
        return EXAMPLE_KEY_NOTICE if self.example_key else None
