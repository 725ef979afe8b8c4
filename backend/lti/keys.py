"""The tool's own RSA key: signs deep-linking responses and the client assertions of service calls.

Generated on first use and kept in ``lti_tool_keys`` (not beside the code: a key in git would let
anyone sign as this tool). Platforms fetch the public half from ``GET /api/v1/lti/jwks``.
"""

from __future__ import annotations

from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import rsa
from pylti1p3.registration import Registration
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.tables import LtiToolKey


def tool_key(db: Session) -> LtiToolKey:
    """The current key (the newest), made now when there is none."""
    key = db.scalar(select(LtiToolKey).order_by(LtiToolKey.id.desc()).limit(1))
    if key is not None:
        return key
    private = rsa.generate_private_key(public_exponent=65537, key_size=2048)
    public_pem = private.public_key().public_bytes(serialization.Encoding.PEM,
                                                   serialization.PublicFormat.SubjectPublicKeyInfo).decode()
    key = LtiToolKey(
        # the RFC 7638 thumbprint: the kid pylti1p3 puts in the header of what it signs with this key
        kid=str(Registration.get_jwk(public_pem)["kid"]),
        private_pem=private.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                          serialization.NoEncryption()).decode(),
        public_pem=public_pem,
    )
    db.add(key)
    db.flush()
    return key


def public_jwk(key: LtiToolKey) -> dict:
    return dict(Registration.get_jwk(key.public_pem))


def jwks(db: Session) -> dict:
    return {"keys": [public_jwk(k) for k in db.scalars(select(LtiToolKey).order_by(LtiToolKey.id))] or
            [public_jwk(tool_key(db))]}
