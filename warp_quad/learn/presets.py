"""The shipped training presets (configs/<task>_<method>.yaml): where they are and how --config names them.

python -m warp_quad.train --config configs/walk2_ours.yaml      # a file
python -m warp_quad.train --config walk2_ours                   # the shipped preset of that name
"""

from __future__ import annotations

from pathlib import Path

from warp_quad.utils.config import ConfigError


def preset_dir() -> Path:
    """configs/ of a repository checkout, else the installed package's warp_quad.configs."""
    repo = Path(__file__).resolve().parents[2] / "configs"
    if repo.is_dir():
        return repo
    from importlib import resources

    return Path(str(resources.files("warp_quad.configs")))


def preset_names() -> list[str]:
    """Names of the shipped presets: walk1_mappo ... walk4_ppo."""
    return sorted(p.stem for p in preset_dir().glob("*.yaml"))


def config_path(name_or_path: str) -> Path:
    """The file --config names: the path itself when it exists or looks like a file, else the preset of that name."""
    path = Path(name_or_path)
    if path.exists() or path.suffix or len(path.parts) > 1:
        return path
    preset = preset_dir() / f"{name_or_path}.yaml"
    if preset.is_file():
        return preset
    raise ConfigError(
        f"config file {name_or_path!r} does not exist and is no preset; presets: {', '.join(preset_names())}"
    )
