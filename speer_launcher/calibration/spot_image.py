"""The rangefinder's spot in one camera frame (pure): its centroid pixel, or why there is none.

The SF11's 850 nm spot on a card or wall, seen by the head's NoIR camera, is a small bright blob on a
smooth background. The background is a wide median of the frame (a lamp's gradient, the card's
shading); the spot is the peak of what stands above it, accepted only when it stands clear of the
frame's own noise (a robust sigma of the residual), is compact, and is alone (a second blob half as
bright elsewhere is a reflection or a lamp: which one is the beam cannot be told from one frame). The
centroid is the residual-weighted mean over the blob above half the peak grown by 2 px, the noise
clipped (sub-pixel: the wings carry the phase; a saturated spot's flat top still centres). Bounded:
one median and a few array passes per frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from speer_common.plan import InputError

MIN_SNR = 10.0  # the peak over the residual's robust sigma (a 12 Mpx frame of pure noise peaks near 5.6)
MIN_PEAK_DN = 20.0  # and over the background, in 8-bit levels
MAX_AREA_PX = 400  # above half the peak: more is not a spot (a lamp, a sunlit patch)
SECOND_PEAK_SHARE = 0.5  # another blob this bright, this far away, makes the spot ambiguous
SECOND_PEAK_DISTANCE_PX = 12
BACKGROUND_KERNEL_PX = 31  # wider than any spot this close or far (odd: cv2's median)
MAX_PIXELS = 4096 * 3072


@dataclass(frozen=True)
class Spot:
    u_px: float
    v_px: float
    snr: float
    area_px: int


def find_spot(image: NDArray[np.generic]) -> Spot:
    """The spot's centroid in a mono or BGR frame; InputError naming why a frame has no usable spot."""
    import cv2

    a = np.asarray(image)
    if a.ndim == 3:
        a = a.astype(np.float32).mean(axis=2)
    if a.ndim != 2 or a.size == 0 or a.size > MAX_PIXELS:
        raise InputError(f"frame of shape {np.shape(image)} is not an image this verb reads")
    scale = 255.0 / 65535.0 if np.asarray(image).dtype == np.uint16 else 1.0
    g = np.ascontiguousarray(a.astype(np.float32) * scale)
    if float(np.ptp(g)) == 0.0:
        raise InputError("a flat frame (black or saturated): no spot")
    bg = cv2.medianBlur(np.clip(g, 0, 255).astype(np.uint8), BACKGROUND_KERNEL_PX).astype(np.float32)
    r = g - bg
    med = float(np.median(r))
    sigma = max(1.4826 * float(np.median(np.abs(r - med))), 0.5)  # 8-bit quantisation floor
    k = int(np.argmax(r))
    v0, u0 = divmod(k, r.shape[1])
    peak = float(r[v0, u0])
    snr = (peak - med) / sigma
    if peak < MIN_PEAK_DN or snr < MIN_SNR:
        raise InputError(f"no spot: the brightest point stands {peak:.1f} levels ({snr:.1f} sigma) above the "
                         f"background (need {MIN_PEAK_DN:g} and {MIN_SNR:g} sigma)")
    above = r >= 0.5 * peak
    _n, labels = cv2.connectedComponents(above.astype(np.uint8), connectivity=8)
    mine = labels == labels[v0, u0]
    area = int(np.count_nonzero(mine))
    if area > MAX_AREA_PX:
        raise InputError(f"the brightest blob covers {area} px (> {MAX_AREA_PX}): a lamp or a lit patch, not a spot")
    others = (labels > 0) & ~mine & (r >= SECOND_PEAK_SHARE * peak)
    if np.any(others):
        vv, uu = np.nonzero(others)
        d = float(np.min(np.hypot(uu - u0, vv - v0)))
        if d > SECOND_PEAK_DISTANCE_PX:
            raise InputError(f"two spots: another blob {d:.0f} px away is over half as bright (a reflection?)")
    # the wings below half the peak carry the sub-pixel phase: weigh the blob grown by 2 px, noise clipped
    grown = cv2.dilate(mine.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    vv, uu = np.nonzero(grown)
    w = np.clip(r[vv, uu].astype(float) - med - 2.0 * sigma, 0.0, None)
    return Spot(float(np.sum(uu * w) / np.sum(w)), float(np.sum(vv * w) / np.sum(w)), float(snr), area)
