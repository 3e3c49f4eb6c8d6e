"""The run manifest ``run.yaml`` that sits beside each experiment's video.

It names the files that belong together (paths relative to the manifest's folder) and the
clock offset between them::

    video: video.mp4
    hall: hall.csv          # t (s), counts
    tray: tray.yaml
    camera: camera.yaml
    time_offset: 0.5        # s, hall-log time of the first video frame
    kind: end_to_end        # end_to_end | reversing | release | custom
    truth: truth.h5         # optional: synth's ground truth
    synth: {...}            # optional: what synth recorded (profile, seed, ...)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, Optional

from pydantic import Field

from coretray_cli.config.base import StrictModel, load_config
from coretray_cli.errors import InputError

MANIFEST_NAME = "run.yaml"


class RunManifest(StrictModel):
    """Which video, hall log, tray and camera make one experiment, and their clock offset."""

    video: str
    hall: str
    tray: str
    camera: str
    time_offset: float = Field(0.0, description="s, hall-log time of video frame 0")
    kind: Literal["end_to_end", "reversing", "release", "custom"] = "custom"
    description: str = ""
    truth: Optional[str] = None
    synth: Optional[dict[str, Any]] = None


class Run:
    """A loaded ``manifest`` with its file paths resolved against the folder of its file
    ``path``."""

    def __init__(self, path: str | Path, manifest: RunManifest):
        self.path = Path(path)
        self.manifest = manifest
        self.folder = self.path.parent

    def file(self, key: str, must_exist: bool = True) -> Optional[Path]:
        """The absolute-ish path named by ``key`` (video, hall, tray, camera, truth); with
        ``must_exist`` a file that is not there is an InputError."""
        name = getattr(self.manifest, key)
        if name is None:
            return None
        p = Path(name) if Path(name).is_absolute() else self.folder / name
        if must_exist and not p.is_file():
            raise InputError(f"names {name!r}, which does not exist ({p})", file=self.path, field=key)
        return p


def load_run(path: str | Path) -> Run:
    """Read the ``run.yaml`` at ``path``; the files it names are checked when asked for
    (:meth:`Run.file`)."""
    return Run(path, load_config(path, RunManifest))
