"""`--cluster tls://` (validation.cluster.security): a cluster that lets in only its own.

A real `dask scheduler --protocol tls` and two `dask worker` processes on 127.0.0.1 with the
certificates of Dask's ``Security.temporary()`` (conftest.Cluster, conftest.certificates). A real
`phong-validate run` through it, with the certificates from ``--tls-ca-file``, ``--tls-cert``,
``--tls-key`` and from Dask's configuration, gives the in-process results; a client without a
certificate, with a stranger's, or over plain tcp:// is refused (exit 2, one line that says why),
and the scheduler itself refuses a TLS peer that shows no certificate. Bad TLS options exit 2
before anything is asked of a scheduler; a tcp:// scheduler off the loopback is warned about once.
"""
from __future__ import annotations

import json
import socket
import ssl
from pathlib import Path

import pytest

from tests.builders import TEST_SCENES
from tests.validation.cluster.conftest import Certificates, Cluster, certificates, client
from tests.validation.cluster.same_results import differences
from validation.commands import main

distributed = pytest.importorskip("distributed")
pytest.importorskip("cryptography")          # Security.temporary() makes its certificates with it

RUN = ["--spp", "16", "--supersample", "2", "--timing-runs", "1"]
SCENE = str(TEST_SCENES / "tiny-glossy.toml")
NO_TLS_CONFIG = {"distributed.comm.tls.ca-file": None, "distributed.comm.tls.client.cert": None,
                 "distributed.comm.tls.client.key": None}


def _doc(out: Path) -> dict:
    return json.loads((Path(out) / "metrics.json").read_text())


@pytest.fixture(scope="module")
def tls_cluster(tmp_path_factory):
    """(Cluster, its Certificates): a scheduler and two workers that speak TLS only."""
    folder = tmp_path_factory.mktemp("tls")
    certs = certificates(folder / "certs")
    c = Cluster(folder / "dask", workers=2, tls=certs)
    yield c, certs
    c.stop()


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    """The scene in this process: (status, metrics.json, the cache its reference is in, which the
    cluster's workers then use through --cache)."""
    out, cache = tmp_path_factory.mktemp("in-process") / "report", tmp_path_factory.mktemp("shared-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PHONG_CACHE", str(cache))
        status = main(["run", SCENE, "-o", str(out), *RUN])
    return status, _doc(out), cache


def _ran_on_the_tls_cluster(doc: dict, address: str) -> None:
    assert doc["settings"]["cluster"]["mode"] == "scheduler" and doc["settings"]["cluster"]["scheduler"] == address
    assert [s["machine"]["worker"][:len("tls://127.0.0.1:")] for s in doc["scenes"]] == ["tls://127.0.0.1:"]


# --------------------------------------------------------------------------- its own are let in

def test_a_run_with_the_certificate_flags_gives_the_in_process_results(tls_cluster, baseline, tmp_path):
    c, certs = tls_cluster
    status, base, cache = baseline
    assert c.address.startswith("tls://127.0.0.1:")
    out = tmp_path / "report"
    p = client(["run", SCENE, "-o", out, *RUN, "--cluster", c.address, *certs.options(), "--cache", cache],
               tmp_path / "client-cache")
    _, stderr = p.communicate(timeout=300)
    assert p.returncode == status, stderr
    doc = _doc(out)
    assert differences(base, doc) == []
    _ran_on_the_tls_cluster(doc, c.address)
    assert "warning" not in stderr and f"running on the scheduler at {c.address} (2 workers now)" in stderr


def test_a_run_with_the_certificates_in_dasks_configuration(tls_cluster, baseline, tmp_path):
    """No TLS flag: the client takes its files from Dask's configuration, here its environment
    variables (as a CI secret would set them)."""
    c, certs = tls_cluster
    status, base, cache = baseline
    out = tmp_path / "report"
    config = {"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": certs.ca, "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": certs.cert,
              "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": certs.key}
    p = client(["run", SCENE, "-o", out, *RUN, "--cluster", c.address, "--cache", cache], tmp_path / "client-cache",
               config)
    _, stderr = p.communicate(timeout=300)
    assert p.returncode == status, stderr
    doc = _doc(out)
    assert differences(base, doc) == []
    _ran_on_the_tls_cluster(doc, c.address)


# --------------------------------------------------------------------------- everyone else is refused

def _refused(argv, out: Path, capsys) -> str:
    """Run ``argv`` in this process (no TLS in Dask's configuration): exit 2, one line on stderr
    (returned), nothing written."""
    import dask
    with dask.config.set(NO_TLS_CONFIG):
        assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert not out.exists()
    return err[0]


def test_a_client_without_certificates_is_refused(tls_cluster, tmp_path, capsys):
    c, _ = tls_cluster
    out = tmp_path / "report"
    assert _refused(["run", SCENE, "-o", str(out), *RUN, "--cluster", c.address], out, capsys) == (
        f"phong-validate: error: --cluster {c.address}: a tls:// scheduler lets in only clients with a certificate "
        f"signed by its CA: give --tls-ca-file and --tls-cert (and --tls-key unless the certificate's file holds the "
        f"key), or set distributed.comm.tls.ca-file and distributed.comm.tls.client.cert in Dask's configuration")


@pytest.mark.parametrize("trusts", ["its own CA", "the cluster's CA"])
def test_a_client_with_a_strangers_certificate_is_refused(tls_cluster, tmp_path, capsys, trusts):
    """A certificate the cluster's CA did not sign: refused whether the client trusts only its own
    CA (it refuses the scheduler's certificate too) or the cluster's (the scheduler refuses it)."""
    c, certs = tls_cluster
    stranger = certificates(tmp_path / "stranger")
    if trusts == "the cluster's CA":
        stranger = Certificates(certs.ca, stranger.cert, stranger.key)
    out = tmp_path / "report"
    line = _refused(["run", SCENE, "-o", str(out), *RUN, "--cluster", c.address, *stranger.options()], out, capsys)
    assert line.startswith(f"phong-validate: error: --cluster {c.address}: the TLS handshake failed ("), line
    assert line.endswith("): the scheduler lets in only certificates signed by its CA, and this client trusts only a "
                         "scheduler signed by --tls-ca-file"), line


def test_a_client_over_plain_tcp_is_refused(tls_cluster, tmp_path, capsys):
    c, _ = tls_cluster
    plain = c.address.replace("tls://", "tcp://")
    out = tmp_path / "report"
    line = _refused(["run", SCENE, "-o", str(out), *RUN, "--cluster", plain], out, capsys)
    assert line.startswith(f"phong-validate: error: --cluster {plain}: cannot reach the Dask scheduler ("), line


def test_the_scheduler_refuses_a_tls_peer_that_shows_no_certificate(tls_cluster):
    """Below Dask's client: a TLS connection that trusts the cluster's CA but shows no certificate
    of its own is cut by the scheduler (mutual TLS), before any message of Dask's is read."""
    c, certs = tls_cluster
    context = ssl.create_default_context(cafile=str(certs.ca))
    context.check_hostname = False                  # Security.temporary()'s certificate names no host
    host, port = c.address.removeprefix("tls://").rsplit(":", 1)
    with socket.create_connection((host, int(port)), timeout=30) as raw, context.wrap_socket(raw) as tls:
        assert _cut(tls) in ("the alert certificate required", "closed")


def _cut(tls) -> str:
    """How the scheduler ended a connection that showed no certificate: its TLS 1.3 alert, or the
    close that can overtake the alert on the way (an EOF, a reset, or an empty read); anything else
    (an answer) is returned as it is, for the assertion to show."""
    try:
        tls.sendall(b"\0" * 64)
        data = tls.recv(64)
    except ssl.SSLEOFError:
        return "closed"
    except ssl.SSLError as e:
        return "the alert certificate required" if "CERTIFICATE_REQUIRED" in str(e) else f"SSLError {e}"
    except (ConnectionResetError, BrokenPipeError):
        return "closed"
    return "closed" if data == b"" else f"answered {data!r}"


# --------------------------------------------------------------------------- bad options, plain schedulers

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _broken(tmp_path: Path) -> dict:
    certs, other = certificates(tmp_path / "mine"), certificates(tmp_path / "other")
    (tmp_path / "not-a-cert.pem").write_text("not a certificate\n")
    return {"certs": certs, "other": other, "junk": tmp_path / "not-a-cert.pem"}


def test_bad_tls_options_exit_2_naming_the_option_and_the_file(tmp_path, capsys):
    f = _broken(tmp_path)
    certs, other, junk = f["certs"], f["other"], f["junk"]
    address, out = f"tls://127.0.0.1:{_free_port()}", tmp_path / "report"
    run = ["run", SCENE, "-o", str(out), *RUN]
    cases = [
        ([*run, "--cluster", address, "--tls-ca-file", junk, "--tls-cert", certs.cert, "--tls-key", certs.key],
         f"phong-validate: error: --tls-ca-file {junk}: cannot load it as CA certificates ("),
        ([*run, "--cluster", address, "--tls-ca-file", certs.ca, "--tls-cert", certs.cert, "--tls-key", other.key],
         f"phong-validate: error: --tls-cert {certs.cert} with --tls-key {other.key}: cannot load the certificate and "
         f"its key (key values mismatch)"),
        ([*run, "--workers", "2", *certs.options()],
         "phong-validate: error: --tls-ca-file, --tls-cert and --tls-key are for --cluster tls://HOST:PORT; a "
         "LocalCluster (--workers) listens on 127.0.0.1 only"),
        ([*run, "--cluster", address.replace("tls://", "tcp://"), *certs.options()],
         f"phong-validate: error: --cluster {address.replace('tls://', 'tcp://')}: --tls-ca-file, --tls-cert and "
         f"--tls-key are for a tls:// scheduler (started with `dask scheduler --protocol tls`)"),
    ]
    for argv, expected in cases:
        assert _refused([str(a) for a in argv], out, capsys).startswith(expected), argv
    with pytest.raises(SystemExit) as e:
        main([*run, "--cluster", address, "--tls-cert", str(tmp_path / "missing.pem")])
    assert e.value.code == 2
    assert f"argument --tls-cert: {tmp_path / 'missing.pem'}: no such file" in capsys.readouterr().err


def test_a_tcp_scheduler_off_the_loopback_is_warned_about_once(tmp_path, capsys, monkeypatch):
    """192.0.2.1 (TEST-NET-1, never routed): the warning, then the connection's failure; the second
    time only the failure."""
    from validation.cluster import client as cluster_client
    monkeypatch.setattr(cluster_client, "CONNECT_TIMEOUT_S", 1)
    address = "tcp://192.0.2.1:8786"
    said = []
    for _ in range(2):
        assert main(["run", SCENE, "-o", str(tmp_path / "out"), *RUN, "--cluster", address]) == 2
        said.append(capsys.readouterr().err.strip().splitlines())
    assert [len(lines) for lines in said] == [2, 1], said
    assert said[0][0] == (f"phong-validate: warning: --cluster {address}: a tcp:// scheduler lets in anyone who can "
                          f"reach its port, and they can run code on its workers (no authentication, no encryption): "
                          f"keep it on a trusted network, or start it with TLS and use tls:// with --tls-ca-file, "
                          f"--tls-cert and --tls-key")
    for lines in said:
        assert lines[-1].startswith(f"phong-validate: error: --cluster {address}: cannot reach the Dask scheduler (")
    assert not (tmp_path / "out").exists()
