"""Who may use a cluster: the TLS certificates this client shows a ``tls://`` scheduler, and the
warning that a ``tcp://`` one lets anyone in.

    security = client_security(address, TlsFiles(ca_file, cert, key))   # distributed.Security, or None
    warn_if_open(address)                                                 # tcp:// off the loopback: once

A scheduler started with ``--protocol tls --tls-ca-file CA --tls-cert CERT --tls-key KEY`` speaks
mutual TLS (Dask's ``distributed.Security``): it accepts a client or worker only if its certificate
is signed by CA, and this client accepts the scheduler only if the scheduler's is. The client's
files come from ``--tls-ca-file``, ``--tls-cert`` and ``--tls-key`` or, for each one not given,
from Dask's configuration (``distributed.comm.tls.ca-file``, ``distributed.comm.tls.client.cert``,
``distributed.comm.tls.client.key``; a YAML file or ``DASK_DISTRIBUTED__COMM__TLS__CA_FILE`` and
friends). They are loaded here, before the connection, so that a missing or broken file is named
in one line (exit 2) rather than in the TLS handshake's words.

A ``tcp://`` scheduler authenticates no one and encrypts nothing: whoever reaches its port can
submit code that its workers run. Outside the loopback interface, :func:`warn_if_open` says so on
stderr, once per address.
"""
from __future__ import annotations

import ipaddress
import re
import ssl
import sys
from dataclasses import dataclass

from validation.errors import ClusterError

__all__ = ["TlsFiles", "TLS_SCHEMES", "client_security", "warn_if_open", "tls_failure"]

#: the address schemes that run over TLS (Dask's tls:// and secure websockets)
TLS_SCHEMES = ("tls", "wss")
#: (Security's field, the option that gives it, Dask's configuration key that does)
_FIELDS = (("tls_ca_file", "--tls-ca-file", "distributed.comm.tls.ca-file"),
           ("tls_client_cert", "--tls-cert", "distributed.comm.tls.client.cert"),
           ("tls_client_key", "--tls-key", "distributed.comm.tls.client.key"))
_WARNED: set[str] = set()


@dataclass(frozen=True)
class TlsFiles:
    """The paths given on the command line (None: not given; Dask's configuration may have it)."""
    ca_file: str | None = None
    cert: str | None = None
    key: str | None = None

    def given(self) -> dict[str, str]:
        """{Security's field: path} of the options given."""
        values = (self.ca_file, self.cert, self.key)
        return {name: v for (name, _, _), v in zip(_FIELDS, values, strict=True) if v is not None}


def _scheme(address: str) -> str:
    return address.split("://", 1)[0] if "://" in address else "tcp"


def client_security(address: str, files: TlsFiles | None):
    """The ``distributed.Security`` of this client for ``address`` (module docstring): None for a
    scheduler that is not reached over TLS; ClusterError (exit 2) for TLS options given for one
    that is not, and for a missing, unreadable or broken certificate."""
    given = files.given() if files is not None else {}
    if _scheme(address) not in TLS_SCHEMES:
        if given:
            raise ClusterError(f"--cluster {address}: --tls-ca-file, --tls-cert and --tls-key are for a tls:// "
                               f"scheduler (started with `dask scheduler --protocol tls`)")
        return None
    from distributed import Security
    security = Security(require_encryption=True, **given)
    where = {name: (flag if name in given else key) for name, flag, key in _FIELDS}
    missing = [(flag, key) for name, flag, key in _FIELDS[:2] if not getattr(security, name)]
    if missing:
        raise ClusterError(f"--cluster {address}: a tls:// scheduler lets in only clients with a certificate signed "
                           f"by its CA: give {' and '.join(f for f, _ in missing)} (and --tls-key unless the "
                           f"certificate's file holds the key), or set {' and '.join(k for _, k in missing)} in "
                           f"Dask's configuration")
    _check_loads(security, where)
    return security


def _check_loads(security, where: dict[str, str]) -> None:
    """ClusterError naming the option (or configuration key) and file that cannot be loaded: the CA
    file as trusted certificates, the certificate with its key. PEM text in the configuration (no
    file) is left to Dask."""
    ca, cert, key = security.tls_ca_file, security.tls_client_cert, security.tls_client_key
    if "-----BEGIN" in "".join(v or "" for v in (ca, cert, key)):
        return
    try:
        context = ssl.create_default_context(cafile=ca)
    except (OSError, ssl.SSLError) as e:
        raise ClusterError(f"{where['tls_ca_file']} {ca}: cannot load it as CA certificates ({_reason(e)})") from None
    try:
        context.load_cert_chain(cert, key)
    except (OSError, ssl.SSLError) as e:
        named = f"{where['tls_client_cert']} {cert}" + (f" with {where['tls_client_key']} {key}" if key else "")
        raise ClusterError(f"{named}: cannot load the certificate and its key ({_reason(e)})") from None


def _reason(e: BaseException) -> str:
    """An OSError or SSLError in a few words: "certificate verify failed: self-signed certificate"."""
    if isinstance(e, ssl.SSLEOFError):
        return "the other side closed the connection in the handshake"
    if isinstance(e, ssl.SSLError) and e.reason:
        words = e.reason.replace("_", " ").lower()
        return f"{words}: {e.verify_message}" if getattr(e, "verify_message", None) else words
    if isinstance(e, OSError) and e.strerror:
        return e.strerror
    return " ".join(str(e).split())


def tls_failure(e: BaseException) -> str | None:
    """The reason of a failed TLS handshake in ``e`` or what led to it, else None. Dask re-raises
    the SSLError as its own CommClosedError, chained (``__cause__``, ``__context__``), kept as a
    StreamClosedError's ``real_error``, or only in its message's ``[SSL: REASON]``."""
    todo, seen = [e], set()
    while todo:
        e = todo.pop(0)
        if e is None or id(e) in seen:
            continue
        seen.add(id(e))
        if isinstance(e, ssl.SSLError):
            return _reason(e)
        m = re.search(r"\[SSL: ([A-Z0-9_]+)\]", str(e))
        if m:
            return m.group(1).replace("_", " ").lower()
        todo += [getattr(e, "real_error", None), e.__cause__, e.__context__]
    return None


def _loopback(address: str) -> bool:
    host = address.split("://", 1)[-1].rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:              # a host name: not resolved here (it may resolve to anything)
        return False


def warn_if_open(address: str) -> None:
    """Say on stderr, once per address, that a plain scheduler off the loopback lets anyone in."""
    if _scheme(address) in TLS_SCHEMES or _loopback(address) or address in _WARNED:
        return
    _WARNED.add(address)
    print(f"phong-validate: warning: --cluster {address}: a {_scheme(address)}:// scheduler lets in anyone who can "
          f"reach its port, and they can run code on its workers (no authentication, no encryption): keep it on a "
          f"trusted network, or start it with TLS and use tls:// with --tls-ca-file, --tls-cert and --tls-key",
          file=sys.stderr, flush=True)
