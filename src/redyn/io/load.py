"""Loading machines: the built-in model files by name, or any model file by path."""

from __future__ import annotations

import warnings
from importlib import resources
from pathlib import Path

from redyn.errors import ModelFileError, ToggleWarning
from redyn.io.circuit import check_initial_state
from redyn.io.modelfile import read_model
from redyn.mechanics.model import Model
from redyn.plant.strokes import check_strokes


def _names(package: str) -> list[str]:
    return sorted(p.name[:-5] for p in resources.files(package).iterdir()
                  if p.name.endswith(".toml"))


def builtin_models() -> list[str]:
    """Names of the machines that ship with redyn."""
    return _names("redyn.models")


def gallery_models() -> list[str]:
    """Names of the gallery's example machines (installed with redyn, loadable by name)."""
    return _names("redyn.models.gallery")


def model_path(name_or_path: str | Path) -> str:
    """The file of a built-in or gallery model name, or the path itself."""
    name = str(name_or_path)
    if not name.strip():                 # (Path("") is ".": "it is a folder" said nothing)
        raise ModelFileError(f"no model named: give a built-in name (built-in: "
                             f"{', '.join(builtin_models())}) or a model file")
    if name in builtin_models():
        return str(resources.files("redyn.models") / f"{name}.toml")
    if name in gallery_models():
        return str(resources.files("redyn.models.gallery") / f"{name}.toml")
    if not Path(name).exists() and not name.endswith(".toml"):
        raise ModelFileError(f"no built-in model or file of that name (built-in: "
                             f"{', '.join(builtin_models())}; gallery: "
                             f"{', '.join(gallery_models())})", name)
    return name


def load_model(name_or_path: str | Path = "forging_manipulator") -> "Model":
    """Load a built-in machine by name ("forging_manipulator", "luffing_boom") or a file;
    a ToggleWarning for each toggle inside a declared range (``Model.toggles``)."""
    mech = read_model(model_path(name_or_path))
    check_initial_state(mech)     # the experiment's pressures within the supply's
    model = Model(mech)
    check_strokes(model)          # zero dead volumes: the chamber must never empty
    warn_toggles(model)
    return model


def warn_toggles(model: "Model") -> None:
    """A ToggleWarning for each toggle inside a declared range, naming its field."""
    for t in model.toggles:
        warnings.warn(f"{model.mechanism.source}, field 'coordinates.{t.coordinate}.range': "
                      f"{t.describe()}", ToggleWarning)


def as_model(model: "Model | str | Path") -> "Model":
    """The model itself, or the one loaded from a built-in name or a file."""
    return model if isinstance(model, Model) else load_model(model)
