"""The ``lens`` section: the Zed 2's distortion and vignetting on the rendered frames.

The defaults are a real Zed 2's factory calibration (Stereolabs' ``SN20157429.conf``, the
``[LEFT_CAM_HD]`` and ``[RIGHT_CAM_HD]`` sections: OpenCV's plumb-bob k1, k2, p1, p2, k3; the
coefficients are the same at every resolution), applied on the paper's rig (f = 2.8 mm on the
5.23 × 2.94 mm sensor, Table A3), whose frame corner lies at a normalised radius of 1.07 (the
real Zed 2's HD corner: 1.37). Vignetting: (1 + r²)^(−2 s), the natural cos⁴ law for s = 1;
s = 0.5 leaves 44 % of the light at the rig's 720p corner (47° off the axis), where data of small
wide-angle lenses give 40–45 % (docs/frames.md).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Annotated

from pydantic import Field

from etsearch.choices import Eye, LensModel
from etsearch.config.section import Section
from etsearch.vision.lens import Distortion, Interpolation, Intrinsics, Lens, Vignetting
from etsearch.vision.lens_model import VignettingModel
from etsearch.vision.stereo import StereoRig

__all__ = ["DistortionConfig", "LensConfig"]

#: A distortion coefficient (bounded: a lens beyond this is no camera's).
_Coefficient = Annotated[float, Field(ge=-10.0, le=10.0)]


class DistortionConfig(Section):
    """One eye's Brown–Conrady coefficients (OpenCV's plumb-bob order).

    Attributes:
        k1, k2, k3: Radial coefficients of r², r⁴, r⁶ [-] (r in normalised pinhole units).
        p1, p2: Tangential (decentring) coefficients [-].
    """

    k1: _Coefficient = 0.0
    k2: _Coefficient = 0.0
    p1: _Coefficient = 0.0
    p2: _Coefficient = 0.0
    k3: _Coefficient = 0.0


#: The factory calibration of a Zed 2 (SN20157429), 1280 × 720 sections.
ZED2_LEFT = DistortionConfig(
    k1=-0.0507349, k2=0.0215087, p1=0.00023685, p2=-0.000739462, k3=-0.00849305
)
ZED2_RIGHT = DistortionConfig(
    k1=-0.0521137, k2=0.0246413, p1=5.16734e-05, p2=-0.000629761, k3=-0.00991697
)


class LensConfig(Section):
    """The lens of both eyes (MuJoCo backend and the commands that render).

    Attributes:
        model: ``"brown_conrady"`` (the default): the frames are rendered a little wider,
            remapped through each eye's distortion and darkened by the vignetting; the marker
            is found in the distorted frame and its centre undistorted before triangulation.
            ``"none"``: the ideal pinhole frames.
        left, right: Each eye's distortion (default: a Zed 2's factory calibration).
        vignetting: ``"cos4"`` (the default), ``"polynomial"`` or ``"none"``.
        vignetting_strength: s [-] of the ``cos4`` model, the relative illumination
            (1 + r²)^(−2 s), in (0, 4] (0.5: 44 % at the 720p corner).
        a2, a4: The ``polynomial`` model's 1 + a2 r² + a4 r⁴ [-].
        interpolation: How the full-resolution frames (where the marker is found) are
            resampled: ``"lanczos4"`` (the default) or ``"linear"``. Bilinear moves the centre
            of the 3–5 px disk by about 0.1 px: the clean marker error over ``cell_lighting``'s
            nodes at 720p is 1.75 mm with it, 1.08 mm with Lanczos (1.04 mm without a lens).
            The estimator's reduced frame is always bilinear.
    """

    model: LensModel = LensModel.BROWN_CONRADY
    left: DistortionConfig = ZED2_LEFT
    right: DistortionConfig = ZED2_RIGHT
    vignetting: Annotated[VignettingModel, Field(strict=False)] = VignettingModel.COS4
    vignetting_strength: Annotated[float, Field(gt=0.0, le=4.0)] = 0.5
    a2: Annotated[float, Field(ge=-10.0, le=10.0)] = 0.0
    a4: Annotated[float, Field(ge=-10.0, le=10.0)] = 0.0
    interpolation: Annotated[Interpolation, Field(strict=False)] = Interpolation.LANCZOS4

    def fall_off(self) -> Vignetting:
        """The vignetting these settings describe (the same for both eyes)."""
        model = VignettingModel(self.vignetting)
        return Vignetting(
            model,
            self.a2 if model == VignettingModel.POLYNOMIAL else 0.0,
            self.a4 if model == VignettingModel.POLYNOMIAL else 0.0,
            self.vignetting_strength if model == VignettingModel.COS4 else 1.0,
        )

    def lens(self, rig: StereoRig, eye: str, scale: float = 1.0) -> Lens:
        """One eye's lens on ``rig``'s frame at ``scale`` of its resolution.

        The same object, and so the same remap maps, for the same arguments.
        """
        d = self.left if Eye(eye) == Eye.LEFT else self.right
        distortion = Distortion(d.k1, d.k2, d.p1, d.p2, d.k3)
        vignetting = self.fall_off()
        w = max(round(rig.width * scale), 1)
        h = max(round(rig.height * scale), 1)
        intrinsics = Intrinsics(
            fx=rig.fx * w / rig.width,
            fy=rig.fy * h / rig.height,
            cx=rig.cx * w / rig.width,
            cy=rig.cy * h / rig.height,
            width=w,
            height=h,
        )
        interpolation = Interpolation(self.interpolation) if scale == 1.0 else Interpolation.LINEAR
        return _lens(intrinsics, distortion, vignetting, interpolation)


@lru_cache(maxsize=16)
def _lens(
    intrinsics: Intrinsics,
    distortion: Distortion,
    vignetting: Vignetting,
    interpolation: Interpolation,
) -> Lens:
    """A lens, kept so that its maps (about 1 s of CPU at 720p) are computed once."""
    return Lens(intrinsics, distortion, vignetting, interpolation=interpolation)
