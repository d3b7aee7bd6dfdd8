"""Where eps_sim finds its config/ tree, and how relative file names in config files resolve.

Search order for the config directory:

1. ``$EPS_SIM_CONFIG_DIR`` if set (a user's own tree);
2. the package's own data (``eps_sim/config``: a symlink to the repository's config/ in a
   source checkout, a copy in an installed wheel or colcon install) — works without
   ``AMENT_PREFIX_PATH``, which the PyPI ROS wheels do not set;
3. the ament index: ``share/eps_sim/config`` of the package's install prefix.
"""
from __future__ import annotations

import os
from pathlib import Path

ENV_CONFIG_DIR = "EPS_SIM_CONFIG_DIR"


#: The package's own data directory (resolved once: a sweep asks for config/ several times a variant).
_PACKAGE_CONFIG = Path(__file__).resolve().parent / "config"


class ConfigNotFoundError(FileNotFoundError):
    """No config/ tree could be found for eps_sim."""


def config_dir() -> Path:
    """The directory holding vehicles/, tyres/, scenarios/ and ros/."""
    env = os.environ.get(ENV_CONFIG_DIR)
    if env:
        path = Path(env)
        if not path.is_dir():
            raise ConfigNotFoundError(f"${ENV_CONFIG_DIR} = {env!r} is not a directory")
        return path
    here = _PACKAGE_CONFIG
    if (here / "vehicles").is_dir():
        return here
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            shared = Path(get_package_share_directory("eps_sim")) / "config"
        except (PackageNotFoundError, KeyError, ValueError, LookupError):
            shared = None
        if shared is not None and shared.is_dir():
            return shared
    except ImportError:
        pass
    raise ConfigNotFoundError("eps_sim config/ not found: not in the package, not in the ament index; "
                              f"set ${ENV_CONFIG_DIR}")


def resolve(name: str | os.PathLike[str], relative_to: str | os.PathLike[str] | None = None) -> Path:
    """Resolve a file named in a config file.

    Absolute paths stay as they are; a relative path is tried next to ``relative_to`` (the
    file that names it) first, then under the config directory.
    """
    path = Path(name)
    if path.is_absolute():
        return path
    if relative_to is not None:
        base = Path(relative_to)
        base = base if base.is_dir() else base.parent
        candidate = base / path
        if candidate.exists():
            return candidate
    candidate = config_dir() / path
    if candidate.exists():
        return candidate
    return path if path.exists() else candidate
