"""`navdata generate --backend pybullet`: a small physics dataset that validates, says which
backend made it, and refuses bit-exact replay; kinematic presets keep their metadata."""

from __future__ import annotations

import json

import pytest

from navdata.cli import main
from navdata.dataset.presets import get_preset, with_backend


def test_kinematic_preset_metadata_has_no_backend():
    """The default keeps the preset dict (and so the dataset bytes) of before backends."""
    p = get_preset("smoke-v1")
    assert p.backend == "kinematic" and "backend" not in p.to_dict()
    assert with_backend(p, "pybullet").to_dict()["backend"] == "pybullet"
    with pytest.raises(ValueError, match="unknown simulator backend 'ode'"):
        with_backend(p, "ode")


def test_generate_bad_backend_is_one_line(tmp_path, capsys):
    rc = main(["generate", "--preset", "smoke-v1", "--episodes", "2", "--backend", "ode",
               "--out", str(tmp_path / "ds"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("navdata: error:") and "\n" not in err
    assert "unknown simulator backend 'ode'" in err and not (tmp_path / "ds").exists()


def test_generate_pybullet_dataset(tmp_path, capsys):
    pytest.importorskip("pybullet")
    out = tmp_path / "phys"
    assert main(["generate", "--preset", "smoke-v1", "--episodes", "2", "--backend",
                 "pybullet", "--out", str(out), "--no-progress"]) == 0
    meta = json.loads((out / "meta" / "navdata.json").read_text())
    assert meta["backend"] == "pybullet" and meta["preset"]["backend"] == "pybullet"
    capsys.readouterr()
    assert main(["validate", str(out)]) == 0
    assert "valid" in capsys.readouterr().out
    assert main(["validate", str(out), "--replay"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("navdata: error:") and "\n" not in err
    assert "bit-exact replay holds only for the kinematic backend" in err
    assert main(["info", str(out)]) == 0
    assert "backend      pybullet" in capsys.readouterr().out
    from navdata.dataset import load
    from navdata.dataset.replay import replay

    ds = load(out)
    assert len(ds) == 2
    with pytest.raises(ValueError, match="pybullet backend"):
        replay(ds)
