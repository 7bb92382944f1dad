"""The pieces run separately (``cosim coordinator`` and ``cosim agent``), over mutual TLS
with an access-control list, configured with ``--config`` JSON5 files as the README's deployment section shows."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import config
from cosim.net import zsession
from cosim.outputs.run_folder import load_timeseries
from cosim.sim.kernel import Result, Simulation
from tests.zenoh.zhelpers import assert_identical, secret_file

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")


def _certs(d: Path) -> None:
    def run(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=d, check=True, capture_output=True, timeout=60)

    run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca-key.pem", "-out", "ca.pem",
        "-days", "2", "-subj", "/CN=cosim test CA")
    for name, cn in (("coordinator", "cosim-coordinator"), ("agent", "cosim-agent")):
        (d / f"{name}.ext").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n"
                                       "keyUsage=digitalSignature,keyEncipherment\n"
                                       "extendedKeyUsage=serverAuth,clientAuth\n")
        run("req", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{name}-key.pem", "-out", f"{name}.csr",
            "-subj", f"/CN={cn}")
        run("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca-key.pem", "-CAcreateserial",
            "-out", f"{name}.pem", "-days", "2", "-extfile", f"{name}.ext")


def test_coordinator_and_agents_over_mutual_tls(tmp_path: Path) -> None:
    _certs(tmp_path)
    port = zsession.free_port()
    tls = {"root_ca_certificate": str(tmp_path / "ca.pem")}
    (tmp_path / "coordinator.json5").write_text(json.dumps({
        "mode": "router",
        "listen": {"endpoints": [f"tls/127.0.0.1:{port}"]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": {**tls, "listen_certificate": str(tmp_path / "coordinator.pem"),
                                       "listen_private_key": str(tmp_path / "coordinator-key.pem"),
                                       "enable_mtls": True}}},
        "access_control": {
            "enabled": True, "default_permission": "deny",
            "rules": [{"id": "cosim", "permission": "allow", "flows": ["ingress", "egress"],
                       "messages": ["put", "declare_subscriber", "liveliness_token",
                                    "declare_liveliness_subscriber", "liveliness_query"],
                       "key_exprs": ["cosim/**"]}],
            "subjects": [{"id": "team", "cert_common_names": ["cosim-agent"]}],
            "policies": [{"rules": ["cosim"], "subjects": ["team"]}],
        },
    }))
    (tmp_path / "agent.json5").write_text(json.dumps({
        "mode": "client",
        "connect": {"endpoints": [f"tls/localhost:{port}"], "timeout_ms": 60000, "exit_on_failure": True},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": {**tls, "connect_certificate": str(tmp_path / "agent.pem"),
                                       "connect_private_key": str(tmp_path / "agent-key.pem"),
                                       "enable_mtls": True}}},
    }))
    out = tmp_path / "out"
    cosim = [sys.executable, "-m", "cosim"]
    secret = ["--secret-file", str(secret_file(tmp_path))]  # the MACs on top of TLS
    coord = subprocess.Popen([*cosim, "coordinator", "--run-id", "tls-test", "--config",
                              str(tmp_path / "coordinator.json5"), "--set", "sim.duration=0.2",
                              "--set", "deploy.startup_timeout_s=120", "--out", str(out), "--quiet",
                              "--no-figures", *secret], stderr=subprocess.PIPE, text=True)
    agents = [subprocess.Popen([*cosim, "agent", "--run-id", "tls-test", "--agents", ids, "--config",
                                str(tmp_path / "agent.json5"), "--quiet", *secret],
                               stderr=subprocess.PIPE, text=True)
              for ids in ("0-4", "5,6,7,8,9")]
    try:
        _, err = coord.communicate(timeout=300)
        assert coord.returncode == 0, err
        for a in agents:
            _, aerr = a.communicate(timeout=60)
            assert a.returncode == 0, aerr
    finally:
        for p in (coord, *agents):
            if p.poll() is None:
                p.kill()
                p.wait()
    cfg = config.resolve({}, ["sim.duration=0.2"])
    summary = json.loads((out / "summary.json").read_text())
    ts = load_timeseries(out / "timeseries.npz")
    ts.pop("seed")
    assert summary["deploy"]["assignment"] == {"0": [0, 1, 2, 3, 4], "5": [5, 6, 7, 8, 9]}
    assert np.isfinite(ts["positions"]).all()
    assert_identical(Simulation(cfg).run(), Result(cfg, summary, ts))


def test_the_documented_json5_examples_load() -> None:
    import re

    import zenoh

    text = (Path(__file__).resolve().parents[2] / "cosim" / "docs" / "deployment.md").read_text()
    blocks = re.findall(r"```json5\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 2
    for b in blocks:
        zenoh.Config.from_json5(b)
