"""The scene a dataset stores, relocatable: asset files named by the package they come from.

The follower simulates MJCF text whose asset paths are absolute (`portable_scene_xml`), so
they point into the virtualenv it was recorded in. A dataset that stored those paths would
replay only there. The stored text instead names each file under robosuite's or acef's model
folders as `robosuite:<path>` or `acef:<path>` (the notation of robot specs), and
`load_model_xml` puts this install's folders back. The substitution is textual: on the
recording machine the loaded text is exactly the one that was simulated.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

from acef.errors import InputError
from acef.robots.model import BUNDLED_MODELS, robosuite_assets

_FILE = re.compile(r'(\sfile=")([^"]*)(")')
# where each root sits inside any install: how absolute paths of older datasets are re-rooted
_ROOTS: dict[str, tuple[str, Callable[[], Path]]] = {
    "robosuite": ("/robosuite/models/assets/", robosuite_assets),
    "acef": ("/acef/robots/models/", lambda: BUNDLED_MODELS),
}


def _sub_files(xml: str, change: Callable[[str], str]) -> str:
    return _FILE.sub(lambda m: m.group(1) + change(m.group(2)) + m.group(3), xml)


def storable_model_xml(xml: str) -> str:
    """`xml` with every asset path under a known package root written as `<root>:<path>`."""
    def relocate(file: str) -> str:
        for name, (marker, _) in _ROOTS.items():
            at = file.rfind(marker)
            if file.startswith("/") and at >= 0:
                return f"{name}:{file[at + len(marker):]}"
        return file
    return _sub_files(xml, relocate)


def load_model_xml(stored: str) -> str:
    """The stored model text with this install's asset paths, ready for `from_xml_string`.

    Datasets recorded before paths were stored relocatably hold absolute paths; those that
    no longer exist are re-rooted into this install's package folders.
    """
    missing: list[str] = []

    def resolve(file: str) -> str:
        for name, (marker, root) in _ROOTS.items():
            if file.startswith(f"{name}:"):
                path = root() / file.removeprefix(f"{name}:")
                break
            at = file.rfind(marker)
            if file.startswith("/") and at >= 0 and not Path(file).is_file():
                path = root() / file[at + len(marker):]
                break
        else:
            path = Path(file)
            if not path.is_absolute():
                return file
        if not path.is_file():
            missing.append(file)
        return str(path)

    xml = _sub_files(stored, resolve)
    if missing:
        more = f" and {len(missing) - 1} more asset files" if len(missing) > 1 else ""
        raise InputError(f"the dataset's model needs {missing[0]}{more}, which are not on this "
                         "machine; install the robot model "
                         "files it was recorded with (for robosuite's: 'pip install --no-deps "
                         "robosuite==1.5.2') or re-record the dataset")
    return xml
