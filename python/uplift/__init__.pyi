import os
from typing import Any, Dict, Iterable, List, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

SAMPLES: int

class Model:
    """A fitted uplift model (immutable; safe to share between threads)."""

    @staticmethod
    def load(path: Union[str, "os.PathLike[str]"]) -> "Model":
        """Loads a model file; OSError (FileNotFoundError) when it cannot be read or is not a model."""
    def save(self, path: Union[str, "os.PathLike[str]"]) -> int:
        """Writes the model file; returns its size in bytes."""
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
) -> Model:
    """Fits a model to built-in atlases and constraint files."""
