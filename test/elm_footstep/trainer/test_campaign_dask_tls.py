"""--scheduler tls://: a campaign task runs on a Dask LocalCluster that speaks only TLS (loopback, a
throw-away CA and certificate made with openssl), and a tls:// address without certificates, or
certificates with a tcp:// address, fail at once with a clear message (CLI, exit code 2)."""
from __future__ import annotations

import argparse
import shutil
import subprocess
from dataclasses import replace

import pytest

from elm_footstep.trainer.campaign import SchedulerTLS, make_executor, scheduler_security


@pytest.fixture(scope="module")
def certs(tmp_path_factory):
    """(ca.pem, node.pem, node.key): a CA and one certificate it signed (scheduler, worker and client)."""
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed")
    d = tmp_path_factory.mktemp("tls")
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    for cmd in (["req", "-x509", *ec, "-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=elm-test-ca"],
                ["req", *ec, "-keyout", "node.key", "-out", "node.csr", "-subj", "/CN=127.0.0.1"],
                ["x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
                 "-out", "node.pem", "-days", "2"]):
        subprocess.run(["openssl", *cmd], cwd=d, check=True, capture_output=True, timeout=60)
    return d / "ca.pem", d / "node.pem", d / "node.key"


def test_tls_address_without_certificates_fails_clearly():
    with pytest.raises(ValueError, match="is TLS: it needs the CA file and this client's certificate"):
        make_executor(0, "tls://127.0.0.1:8786")
    with pytest.raises(ValueError, match="not tls://HOST:PORT"):
        scheduler_security("tcp://127.0.0.1:8786", SchedulerTLS(ca_file="ca.pem"))
    with pytest.raises(ValueError, match="without a tls:// scheduler"):
        make_executor(1, "", tls=SchedulerTLS(cert="x.pem"))
    with pytest.raises(ValueError, match="is not a file"):
        scheduler_security("tls://127.0.0.1:8786", SchedulerTLS("/nonexistent/ca.pem", "/nonexistent/c.pem"))
    assert scheduler_security("tcp://127.0.0.1:8786") is None and scheduler_security("") is None


def test_cli_refuses_a_tls_scheduler_without_certificates(tmp_path, capsys):
    from elm_footstep.commands.train import add_arguments, run

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--out", str(tmp_path / "c"), "--scheduler", "tls://127.0.0.1:8786"])
    assert run(args) == 2
    assert "needs the CA file" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()  # refused before any work


@pytest.mark.slow
def test_campaign_task_on_a_tls_local_cluster(tmp_path, certs):
    distributed = pytest.importorskip("distributed")
    from distributed.security import Security

    from elm_footstep.trainer import finished_cases, load_preset, run_campaign

    ca, cert, key = map(str, certs)
    security = Security(tls_ca_file=ca, tls_scheduler_cert=cert, tls_scheduler_key=key, tls_worker_cert=cert,
                        tls_worker_key=key, tls_client_cert=cert, tls_client_key=key, require_encryption=True)
    tiny = load_preset("tiny")
    preset = replace(tiny, name="dask-tls-test", n_cases=1, wave_size=1, max_evals=2, popsize=2,
                     protocol=replace(tiny.protocol, duration_s=0.5), opt_duration_s=0.3)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  protocol="tls://", security=security, dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://")
        executor, close = make_executor(0, address, tls=SchedulerTLS(ca, cert, key))  # the --scheduler path
        try:
            summary = run_campaign(tmp_path, preset, seed=5, executor=executor)
        finally:
            close()
    assert summary.solved_now == 1
    assert sorted(finished_cases(tmp_path)) == [0]
    assert (tmp_path / "bags" / "case_00000" / "metadata.yaml").is_file()


@pytest.mark.ros
def test_trainer_node_refuses_a_tls_scheduler_without_certificates(tmp_path):
    import sys

    from repo_paths import REPO
    from ros_testing import ros_env, unique_domain_id

    cmd = [sys.executable, "-m", "elm_footstep.nodes.trainer", "--ros-args", "--params-file",
           str(REPO / "config" / "trainer.yaml"), "-p", f"out:={tmp_path / 'c'}", "-p", "scheduler:=tls://127.0.0.1:8786"]
    run = subprocess.run(cmd, env=ros_env(unique_domain_id(), tmp_path), cwd=REPO, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "needs the CA file and this client's certificate" in run.stderr
    assert not (tmp_path / "c").exists()
