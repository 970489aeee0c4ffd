"""Constrained spectral uplifting: RGB to reflectance spectra that honour measured atlases.

>>> import numpy as np, uplift
>>> model = uplift.fit(atlas="munsell")                 # or uplift.Model.load("munsell.uplift")
>>> spectra = model.uplift(np.zeros((4, 4, 3), np.uint8))   # (4, 4, 81) float32
"""

from typing import Iterable, Optional, Union
import os

from . import _uplift
from .client import Client, ServiceError
from ._uplift import (
    EmissionModel,
    Fetched,
    Model,
    SAMPLES,
    atlas,
    delta_e2000,
    illuminant,
    illuminant_names,
    reflectance_lab,
    reflectance_rgb,
    reflectance_xyz,
    solve_appearance,
    to_srgb8,
    xyz_to_lab,
    xyz_to_rgb,
)

__all__ = [
    "Client",
    "EmissionModel",
    "Fetched",
    "Model",
    "SAMPLES",
    "ServiceError",
    "atlas",
    "delta_e2000",
    "fit",
    "fit_emission",
    "illuminant",
    "illuminant_names",
    "reflectance_lab",
    "reflectance_rgb",
    "reflectance_xyz",
    "solve_appearance",
    "to_srgb8",
    "xyz_to_lab",
    "xyz_to_rgb",
]


def fit(
    atlas: Union[str, Iterable[str], None] = None,
    constraints: Iterable[Union[str, "os.PathLike[str]"]] = (),
    gamut: str = "srgb",
    depth: int = 5,
    field: str = "auto",
    appearance: Iterable[Union[str, "os.PathLike[str]"]] = (),
    appearance_fallback: str = "fail",
) -> Model:
    """Fits a model to built-in atlases ("munsell", "tcs", "ces"), constraint files (CSV,
    ART text, CxF3, CGATS.17 as i1Profiler exports it, ArgyllCMS .ti3 and .sp; spectra short of
    380-780 nm extended by repeating the nearest measured value) and appearance files (CSV `name,r,g,b,illuminant,L,a,b` or JSON: an RGB and
    its colours under other lights), as `uplift fit --atlas ... --constraints ... --appearance
    ...` does. `field` as `uplift fit --field`: "cached" (graded tree, fastest queries), "direct"
    (evaluated at each query, for libraries of many thousands of swatches) or "auto" (direct above
    4,000 constraints). An appearance target out of reach raises ValueError naming the nearest
    reachable colour, unless `appearance_fallback="nearest"` takes it."""
    if atlas is None:
        atlases = []
    elif isinstance(atlas, str):
        atlases = [atlas]
    else:
        atlases = list(atlas)
    return _uplift.fit(
        atlases,
        [os.fspath(c) for c in constraints],
        gamut,
        depth,
        field,
        [os.fspath(a) for a in appearance],
        appearance_fallback,
    )


def fit_emission(
    lamps: Union[str, Iterable[str]] = "all",
    constraints: Iterable[Union[str, "os.PathLike[str]"]] = (),
    gamut: str = "srgb",
) -> EmissionModel:
    """Fits an emission model (lights, HDR radiance), as `uplift fit --emission` does: exact at
    the built-in lamps `lamps` names ("all", "none", "F11,LED-B3" or a list of names) and at the
    emission spectra of `constraints` files (any format `fit` reads, each entry relative to its
    peak); blackbody and daylight spectra near their loci, smooth non-negative spectra
    elsewhere. `EmissionModel.spectrum(rgb)` then gives float64 spectra whose RGB is `rgb`."""
    if not isinstance(lamps, str):
        lamps = ",".join(lamps) or "none"
    return _uplift.fit_emission(lamps, [os.fspath(c) for c in constraints], gamut)
