"""The argument types of ``phong-validate``'s options: every count goes through one positive-integer
type, and the limits are the scene loader's (phong.scene), never copies of them."""
from __future__ import annotations

import argparse
import dataclasses
import os
import re

from phong.cli import positive_int
from phong.scene import MAX_SUPERSAMPLE
from validation.cluster.security import TlsFiles
from validation.publish.style import DEFAULT_STYLE, STYLES

__all__ = ["positive_int", "non_negative_int", "supersample", "spp", "add_figure_style", "commit_sha",
           "scheduler_address", "readable_file", "add_cluster", "add_scene_inputs", "defines"]


def _integer(text: str, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None


def non_negative_int(text: str) -> int:
    v = _integer(text, "a non-negative integer")
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {v}")
    return v


def supersample(text: str) -> int:
    """k of the k x k box filter: 1 .. phong.scene.MAX_SUPERSAMPLE."""
    v = _integer(text, f"an integer in 1..{MAX_SUPERSAMPLE}")
    if not 1 <= v <= MAX_SUPERSAMPLE:
        raise argparse.ArgumentTypeError(f"expected an integer in 1..{MAX_SUPERSAMPLE}, got {v}")
    return v


def spp(text: str) -> int:
    """Samples per pixel of a reference: at least 2 (a standard error needs two samples)."""
    v = positive_int(text)
    if v < 2:
        raise argparse.ArgumentTypeError(f"expected at least 2 (a standard error needs two samples), got {v}")
    return v


def spp_or_auto(text: str) -> int | str:
    """Samples per pixel of a reference, or "auto" (until precise enough: validation.mitsuba.auto_spp)."""
    if text == "auto":
        return text
    try:
        return spp(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected \"auto\" or an integer of at least 2, got {text!r}") from None


def _define(text: str) -> tuple[str, str]:
    from phong.inputs import parse_define
    try:
        return parse_define(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_scene_inputs(parser) -> None:
    """``-D KEY=VALUE`` (a Mitsuba XML scene's ``<default>`` parameters, as ``mitsuba -D``) and
    ``--skip-unsupported`` (render the rest of a scene whose plugins the native side cannot draw)."""
    parser.add_argument("-D", "--define", action="append", type=_define, default=[], metavar="KEY=VALUE",
                        dest="defines", help="set a Mitsuba XML scene's <default> parameter (repeatable)")
    parser.add_argument("--skip-unsupported", action="store_true",
                        help="leave out (and name) the XML plugins the native side cannot draw, instead of exit 2")


def defines(args) -> dict[str, str]:
    """The ``-D`` defines of ``args`` as a dict (a later KEY wins, as in Mitsuba)."""
    return dict(getattr(args, "defines", None) or [])


def add_figure_style(parser) -> None:
    """``--figure-style screen|paper``: the size and fonts of the command's figures
    (validation.publish.style; the command draws inside ``figures.style(args.figure_style)``)."""
    parser.add_argument("--figure-style", choices=tuple(STYLES), default=DEFAULT_STYLE,
                        help="figures for the screen (default) or for a paper: one column, 3.5 in wide, "
                             "8 pt fonts, PNG at 300 dpi; every figure is also written as PDF and SVG")


def commit_sha(text: str) -> str:
    """A git commit id: 4 to 64 hex digits (SHA-1 or SHA-256, in full or abbreviated), lower case."""
    if not re.fullmatch(r"[0-9a-fA-F]{4,64}", text):
        raise argparse.ArgumentTypeError(f"expected a commit SHA (4 to 64 hex digits), got {text!r}")
    return text.lower()


def scheduler_address(text: str) -> str:
    """A Dask scheduler's address: ``tls://HOST:PORT`` or ``tcp://HOST:PORT`` (or ucx://, ws://,
    wss://), or ``HOST:PORT`` for tcp://."""
    if re.fullmatch(r"[^\s:/]+:\d{1,5}", text):
        return f"tcp://{text}"
    if not re.fullmatch(r"(tcp|tls|ucx|ws|wss)://[^\s/]+:\d{1,5}", text):
        raise argparse.ArgumentTypeError(f"expected a scheduler address tcp://HOST:PORT or tls://HOST:PORT, "
                                         f"got {text!r}")
    return text


def readable_file(text: str) -> str:
    """The path of a file this process can read (as given)."""
    if not os.path.isfile(text):
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    if not os.access(text, os.R_OK):
        raise argparse.ArgumentTypeError(f"{text}: cannot read it (permission denied)")
    return text


class _TlsFile(argparse.Action):
    """One of --tls-ca-file, --tls-cert, --tls-key: into ``args.tls``, a TlsFiles (its field: ``const``)."""

    def __call__(self, parser, namespace, values, option_string=None):
        namespace.tls = dataclasses.replace(namespace.tls or TlsFiles(), **{self.const: values})


def add_cluster(parser, unit: str) -> None:
    """``--workers N | --cluster ADDRESS``, ``--cache DIR`` and, for a tls:// ADDRESS, ``--tls-ca-file``,
    ``--tls-cert``, ``--tls-key`` (validation.cluster): where the command's units of work (``unit``:
    "scene", "sweep point", ...) run, and the cache they use. ``args.tls``: a TlsFiles, or None."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--workers", type=positive_int, metavar="N",
                       help=f"run each {unit} as a task on a Dask LocalCluster of N worker processes on this "
                            f"machine (127.0.0.1); default: in this process")
    group.add_argument("--cluster", type=scheduler_address, metavar="tls://HOST:PORT",
                       help=f"run each {unit} as a task on the Dask scheduler at this address (started with "
                            f"`dask scheduler`, its workers with `dask worker ADDRESS --nthreads 1`); tls:// with "
                            f"the certificates below; a tcp:// scheduler lets in anyone who reaches it: keep it on "
                            f"a trusted network")
    parser.add_argument("--cache", metavar="DIR",
                        help="the reference cache (default $PHONG_CACHE, else ~/.cache/phong-validation); with "
                             "--cluster, the folder every worker uses, shared storage or not (without it, each "
                             "worker's own $PHONG_CACHE); what a worker renders also lands in this process's cache")
    parser.set_defaults(tls=None)
    for flag, field, what in (("--tls-ca-file", "ca_file", "the CA certificates (PEM) that signed the scheduler's "
                                                          "certificate, and this client's"),
                              ("--tls-cert", "cert", "this client's certificate (PEM), signed by that CA"),
                              ("--tls-key", "key", "its private key (PEM), unless the certificate's file holds it")):
        parser.add_argument(flag, action=_TlsFile, const=field, dest="tls", default=argparse.SUPPRESS,
                            type=readable_file, metavar="FILE",
                            help=f"with --cluster tls://: {what}; default: Dask's configuration "
                                 f"(distributed.comm.tls.*)")
