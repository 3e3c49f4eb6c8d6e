"""The run manifest: loading, resolving paths beside it, naming missing files."""

import pytest
import yaml

from coretray_cli.config.run import load_run
from coretray_cli.errors import InputError


def _manifest(tmp_path, **changes):
    for name in ("video.mp4", "hall.csv", "tray.yaml", "camera.yaml"):
        (tmp_path / name).write_text("x")
    data = {"video": "video.mp4", "hall": "hall.csv", "tray": "tray.yaml", "camera": "camera.yaml",
            "time_offset": 0.25, "kind": "release"}
    data.update(changes)
    p = tmp_path / "run.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_paths_resolve_beside_the_manifest(tmp_path):
    run = load_run(_manifest(tmp_path))
    assert run.file("hall") == tmp_path / "hall.csv"
    assert run.manifest.time_offset == 0.25 and run.manifest.kind == "release"
    assert run.file("truth") is None


def test_missing_file_is_named_with_its_key(tmp_path):
    run = load_run(_manifest(tmp_path, camera="gone.yaml"))
    with pytest.raises(InputError) as info:
        run.file("camera")
    assert info.value.field == "camera" and "gone.yaml" in info.value.message
    assert str(tmp_path / "run.yaml") in info.value.message


@pytest.mark.parametrize("change, field", [({"kind": "sideways"}, "kind"), ({"fps": 30}, "fps"),
                                           ({"time_offset": "soon"}, "time_offset")])
def test_bad_manifest(tmp_path, change, field):
    with pytest.raises(InputError) as info:
        load_run(_manifest(tmp_path, **change))
    assert info.value.field == field
