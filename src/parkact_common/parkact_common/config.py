"""Where the parameter files are: the source tree's ``config/`` or the installed copy."""
from __future__ import annotations

import os
from pathlib import Path


def config_dir() -> Path:
    """``$PARKACT_CONFIG_DIR``, else ``$PARKACT_ROOT/config``, else ``share/parkact_common/config``."""
    env = os.environ.get("PARKACT_CONFIG_DIR")
    if env:
        return Path(env)
    root = os.environ.get("PARKACT_ROOT")
    if root and (Path(root) / "config").is_dir():
        return Path(root) / "config"
    # symlink-installed or run from the source tree: src/parkact_common/parkact_common/config.py
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "config" / "plant.yaml").is_file():
            return parent / "config"
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory("parkact_common")) / "config"
    except Exception:  # noqa: BLE001 - ament index absent or package not installed
        pass
    raise FileNotFoundError("parkact: cannot find the config/ directory; set PARKACT_CONFIG_DIR")


def config_path(*parts: str) -> Path:
    return config_dir().joinpath(*parts)


def resolve_config_file(name_or_path: str, subdir: str = "", suffix: str = ".yaml") -> Path:
    """A path as given if it exists, else ``config/SUBDIR/NAME.yaml``."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    candidate = config_dir() / subdir / (name_or_path if name_or_path.endswith(suffix) else name_or_path + suffix)
    if candidate.is_file():
        return candidate
    raise FileNotFoundError(f"no such file: {name_or_path} (nor {candidate})")
