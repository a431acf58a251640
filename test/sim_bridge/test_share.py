"""The package finds its shipped files from where it is installed, and a missing one is one line."""
from __future__ import annotations

from pathlib import Path

from elm_footstep import cli
from sim_bridge import share


def test_install_prefix_share_is_beside_the_lib_holding_the_code(tmp_path):
    venv = tmp_path / "venv"
    assert share.install_prefix_share(venv / "lib" / "python3.11" / "site-packages" / "elm_footstep") == \
        venv / "share" / "elm_footstep"
    colcon = tmp_path / "install" / "elm_footstep"
    assert share.install_prefix_share(colcon / "lib" / "python3.12" / "site-packages" / "elm_footstep") == \
        colcon / "share" / "elm_footstep"
    assert share.install_prefix_share(Path("/usr/lib/python3/dist-packages/elm_footstep")) == \
        Path("/usr/share/elm_footstep")


def test_a_missing_share_file_ends_the_command_in_one_line(monkeypatch, tmp_path, capsys):
    """`evaluate --policy ip-base:medium_tuned` needs config/trainer.yaml: not found -> one line, exit 2
    (it was a FileNotFoundError traceback; evaluate catches only ValueError)."""
    found = share.share_candidates  # (the robot folders stay where they are)
    monkeypatch.setattr(share, "share_candidates",
                        lambda relative: found(relative) if relative == "config/robots" else [tmp_path / relative])
    code = cli.main(["evaluate", "--policy", "ip-base:medium_tuned", "--impulses", "2", "--workers", "1",
                     "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("elm-footstep: config/trainer.yaml of package elm_footstep is not installed (looked in "
                          f"{tmp_path / 'config' / 'trainer.yaml'})"), err
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
