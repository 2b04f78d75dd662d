"""`epr render` says in one line what a scene's files ask for that epr does not model, and says
nothing with --quiet."""

from __future__ import annotations

from epr import cli


def test_material_library_noted_in_one_line(tmp_path, capsys):
    (tmp_path / "m.obj").write_text("mtllib gone.mtl\nusemtl wood\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = tmp_path / "s.toml"
    scene.write_text('[[object]]\nmesh = "m.obj"\n')
    out = tmp_path / "f.png"
    assert cli.main(["render", str(scene), "--size", "16x12", "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    notes = [line for line in err if line.startswith("epr: note: ")]
    assert len(notes) == 1 and "'gone.mtl' (absent)" in notes[0] and "material 'wood'" in notes[0]
    assert not any("InputNotice" in line or "warnings.warn" in line for line in err)
    assert out.exists()
    # another file (another message: Python shows each warning once), with --quiet: nothing
    (tmp_path / "n.obj").write_text((tmp_path / "m.obj").read_text())
    scene.write_text('[[object]]\nmesh = "n.obj"\n')
    assert cli.main(["render", str(scene), "--size", "16x12", "--out", str(out)]) == 0
    assert "'n.obj'" in capsys.readouterr().err
    (tmp_path / "q.obj").write_text((tmp_path / "m.obj").read_text())
    scene.write_text('[[object]]\nmesh = "q.obj"\n')
    assert cli.main(["render", str(scene), "--size", "16x12", "--out", str(out), "--quiet"]) == 0
    assert "note" not in capsys.readouterr().err
