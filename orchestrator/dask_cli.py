"""Command-line options for securing Dask connections (shared by `railtrack sweep` and `study`).

``--tls-ca-file/--tls-cert/--tls-key`` build a mutual-TLS ``Security`` (parallel.tls_security);
without them Dask's own configuration applies (``distributed.comm.tls.*`` in a Dask config file,
or the ``DASK_DISTRIBUTED__COMM__TLS__*`` environment variables). docs/sweeps.md shows a secured
cluster.
"""
from __future__ import annotations

import argparse


def add_security_options(p: argparse.ArgumentParser) -> None:
    """Add the TLS options to a subcommand's parser."""
    g = p.add_argument_group("securing the Dask connections (mutual TLS; see docs/sweeps.md)")
    g.add_argument("--tls-ca-file", metavar="PEM", help="CA certificate that signed the cluster's certificates")
    g.add_argument("--tls-cert", metavar="PEM", help="this client's certificate (also used by an embedded cluster)")
    g.add_argument("--tls-key", metavar="PEM", help="its private key (default: inside --tls-cert)")


def security_from_args(args: argparse.Namespace):
    """The Security of the options (None when none is given). ValueError naming a missing
    option; FileNotFoundError naming a missing file."""
    from orchestrator.experiments.parallel import tls_security

    ca, cert, key = args.tls_ca_file, args.tls_cert, args.tls_key
    if ca is None and cert is None and key is None:
        return None
    if ca is None or cert is None:
        raise ValueError("--tls-ca-file and --tls-cert go together (and --tls-key unless the key is in the cert file)")
    return tls_security(ca, cert, key)
