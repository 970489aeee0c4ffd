import os
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

SAMPLES: int

from .client import Client as Client, ServiceError as ServiceError

class Model:
    """A fitted uplift model (immutable; safe to share between threads)."""

    @staticmethod
    def load(path: Union[str, "os.PathLike[str]"]) -> "Model":
        """Loads a model file; OSError (FileNotFoundError) when it cannot be read or is not a model."""
    def save(self, path: Union[str, "os.PathLike[str]"], with_cache: bool = False) -> int:
        """Writes the model file; returns its size in bytes. with_cache also stores what loading
        builds (a bigger file that loads in milliseconds)."""
    def mismatch(
        self,
        rgb: Sequence[float],
        illuminant: str,
        encoding: str = "srgb",
        directions: int = 200,
    ) -> Dict[str, Any]:
        """The metamer mismatch region of one colour under `illuminant`: `boundary` (per
        direction `direction`, `xyz`, `lab`, `reflectance`), `extent`, and `answer` and `sigmoid`
        placed in it, as `uplift mismatch --json` prints."""
    def uplift(
        self,
        rgb: npt.ArrayLike,
        encoding: str = "srgb",
        out: Optional[npt.NDArray[np.float32]] = None,
    ) -> npt.NDArray[np.float32]:
        """(..., 3) RGB (float, or uint8 texels) -> (..., 81) float32 spectra, 380-780 nm at 5 nm.
        encoding: "srgb", "linear" or "srgb8". ValueError names the first bad element. With
        out (C-contiguous float32 of shape (..., 81)), writes there and returns it."""
    def eval(
        self, rgb: npt.ArrayLike, wavelengths: Sequence[float], encoding: str = "srgb"
    ) -> npt.NDArray[np.float32]:
        """(..., 3) RGB -> (..., len(wavelengths)) float32 at those wavelengths (nm)."""
    def fetch(self, rgb: npt.ArrayLike, encoding: str = "srgb") -> "Fetched":
        """Looks up (..., 3) RGB once (rgb2spec's fetch) -> a Fetched of n rows in C order."""
    @property
    def wavelengths(self) -> npt.NDArray[np.float64]:
        """The 81 wavelengths of uplift()'s spectra, nm."""
    @property
    def constraint_names(self) -> List[str]:
        """Names of the model's constraints, in index order."""
    @property
    def constraint_rgb(self) -> npt.NDArray[np.float64]:
        """Linear RGB of each constraint, (n, 3) float64."""
    def info(self) -> Dict[str, Any]:
        """The summary `uplift inspect` prints, as a dict."""

def fit(
    atlas: Union[str, Iterable[str], None] = None,
    constraints: Iterable[Union[str, "os.PathLike[str]"]] = (),
    gamut: str = "srgb",
    depth: int = 5,
    field: str = "auto",
    appearance: Iterable[Union[str, "os.PathLike[str]"]] = (),
    appearance_fallback: str = "fail",
) -> Model:
    """Fits a model to built-in atlases, constraint files and appearance files."""

class Fetched:
    """Colours looked up once by Model.fetch, evaluated later at any wavelengths."""

    def __len__(self) -> int: ...
    def eval(
        self, wavelengths: npt.ArrayLike, index: Optional[npt.NDArray[np.int64]] = None
    ) -> npt.NDArray[np.float32]:
        """(k,) wavelengths shared by all rows, or (m, k) one row per evaluated row; rows are all
        of them, or index[j] for output row j. Returns (m, k) float32 (clamped to 380-780 nm)."""
    def blend(
        self, rows: Sequence[int], weights: Sequence[float], wavelengths: Sequence[float]
    ) -> List[float]:
        """sum(weights[t] * row rows[t]) at each wavelength: one shading point's filter taps."""

def atlas(name: str) -> Dict[str, Any]:
    """A built-in atlas ("munsell", "tcs", "ces"): {"names": [...], "spectra": (n, 81) float64}."""
def illuminant(name: str) -> npt.NDArray[np.float64]:
    """Relative spectral power of a shipped illuminant ("D65", "F11", "LED-B3", ...), (81,)."""
def illuminant_names() -> List[str]:
    """Canonical names of the shipped illuminants."""
def reflectance_rgb(spectra: npt.ArrayLike, gamut: str = "srgb") -> npt.NDArray[np.float64]:
    """(..., 81) reflectances -> (..., 3) linear RGB under D65."""
def reflectance_lab(spectra: npt.ArrayLike, illuminant: str = "D65") -> npt.NDArray[np.float64]:
    """(..., 81) reflectances -> (..., 3) CIELAB under the illuminant (CIE 1931 2 degree)."""
def xyz_to_lab(xyz: npt.ArrayLike, white: Sequence[float]) -> npt.NDArray[np.float64]:
    """(..., 3) XYZ -> (..., 3) CIELAB relative to white (XYZ on the same scale)."""
def to_srgb8(rgb: npt.ArrayLike) -> npt.NDArray[np.uint8]:
    """(..., 3) linear RGB -> (..., 3) 8-bit sRGB texels (clamped, encoded, rounded)."""
def xyz_to_rgb(xyz: npt.ArrayLike, gamut: str = "srgb") -> npt.NDArray[np.float64]:
    """(..., 3) XYZ -> (..., 3) linear RGB of the gamut (D65 white of reflectance 1 -> (1, 1, 1))."""
def delta_e2000(lab1: npt.ArrayLike, lab2: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """CIEDE2000 between two (..., 3) CIELAB arrays of one shape -> (...)."""

def reflectance_xyz(spectra: npt.ArrayLike, illuminant: str = "D65") -> npt.NDArray[np.float64]:
    """(..., 81) reflectances -> (..., 3) CIE XYZ under `illuminant`, the perfect white at Y = 1."""

def solve_appearance(
    rgb: Sequence[float],
    targets: Sequence[tuple],
    gamut: str = "srgb",
    fallback: str = "fail",
) -> Dict[str, Any]:
    """One appearance constraint: the smoothest reflectance with linear `rgb` and each
    `(illuminant, (L, a, b))` target; `{"reflectance", "targets": [...]}`. A target out of reach
    raises ValueError naming the nearest reachable colour, unless fallback="nearest"."""

class EmissionModel:
    """An emission model: linear RGB radiance (unbounded) -> emission spectra (float64)."""
    @staticmethod
    def load(path: Union[str, "os.PathLike[str]"]) -> "EmissionModel": ...
    def save(self, path: Union[str, "os.PathLike[str]"]) -> int: ...
    def spectrum(self, rgb: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(..., 3) radiance -> (..., 81) spectra on 380-780 nm at 5 nm; RGB preserved."""
    def eval(self, rgb: npt.ArrayLike, wavelengths: Sequence[float]) -> npt.NDArray[np.float64]:
        """(..., 3) radiance -> (..., len(wavelengths)) spectra, linear between samples."""
    def blend(self, rgb: Sequence[float]) -> Dict[str, Any]: ...
    def rgb(self, spectrum: Sequence[float]) -> Tuple[float, float, float]: ...
    @property
    def lamp_names(self) -> List[str]: ...
    @property
    def lamp_spectra(self) -> npt.NDArray[np.float64]: ...
    @property
    def gamut(self) -> str: ...
    @property
    def wavelengths(self) -> npt.NDArray[np.float64]: ...

def fit_emission(
    lamps: Union[str, Iterable[str]] = "all",
    constraints: Iterable[Union[str, "os.PathLike[str]"]] = (),
    gamut: str = "srgb",
) -> EmissionModel: ...
