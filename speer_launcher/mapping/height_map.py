"""The launcher's floor height map: a regular grid of heights with a 1-sigma each, NaN = unknown.

Launch frame (REP 103): origin the tube exit, x toward the pit, y left, z up; metres. Cell [r, c]
(row r along y, column c along x) is centred at (x0_m + c * resolution_m, y0_m + r * resolution_m)
and holds the floor height at that centre (`height_m`) and its 1-sigma vertical error (`sigma_m`,
NaN exactly where the height is unknown). `source` says where the heights came from ("prior DTM",
"scout stereo", "prior DTM+scout stereo").

What the map promises, and the tests check against a known terrain (test/launcher/test_floor_map.py):
a known cell's error is within 2 sigma for >= 90 % of cells; an unknown cell is NaN, never a guess.

- from_points() bins triangulated points (stereo.py) into cells: per-cell inverse-variance mean; the
  sigma is the larger of what the points' own sigmas give and what their spread gives (the spread
  variance of the mean, inflated by Student's t for few points), plus a correlated part that more
  points do not average down (a pose error moves every point of a pair together).
- merge() fuses two maps per cell (inverse variance) onto the first map's grid, the other resampled
  bilinearly; where they disagree beyond their sigmas (chi-square > 1) the fused sigma is scaled up by
  the Birge ratio, so a wrong prior cannot make the fused map over-confident.
- to_npz()/from_npz(): the file is untrusted (a downlinked or operator-supplied map): every key,
  dtype, shape, value and size is checked before use, and a refusal is a MapError naming the field.
"""

from __future__ import annotations

import math
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from speer_common.plan import InputError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
MaskFn = Callable[[FloatArray, FloatArray], BoolArray]

MAX_CELLS_PER_SIDE = 4096  # 16.8 M cells, 134 MB per float64 layer: a bound on what a file may ask for
MIN_RESOLUTION_M = 1e-3
MAX_RESOLUTION_M = 1e3
MAX_COORD_M = 1e6  # a launch-frame origin further than 1000 km is not a pit map
MAX_SOURCE_CHARS = 256
NPZ_FORMAT_VERSION = 1
NPZ_KEYS = ("format_version", "x0_m", "y0_m", "resolution_m", "height_m", "sigma_m", "source")
_ONE_SIGMA_P = 0.5 * (1.0 + math.erf(1.0 / math.sqrt(2.0)))  # 0.8413: the t quantile that is 1 sigma


class MapError(InputError):
    """A height map (arguments or a file) is malformed: `field` names what, `reason` says why."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"height map: {field}: {reason}")
        self.field = field
        self.reason = reason


@dataclass(frozen=True)
class Ellipse:
    """A region of the launch plane: centre (cx_m, cy_m), semi-axes ax_m along x and ay_m along y."""

    cx_m: float
    cy_m: float
    ax_m: float
    ay_m: float

    def __post_init__(self) -> None:
        for name in ("cx_m", "cy_m", "ax_m", "ay_m"):
            if not math.isfinite(getattr(self, name)):
                raise MapError(f"region.{name}", "must be finite")
        if self.ax_m <= 0 or self.ay_m <= 0:
            raise MapError("region", f"semi-axes must be > 0, got {self.ax_m}, {self.ay_m}")

    def contains(self, x: FloatArray, y: FloatArray) -> BoolArray:
        return np.asarray(((x - self.cx_m) / self.ax_m) ** 2 + ((y - self.cy_m) / self.ay_m) ** 2 <= 1.0)

    def area_m2(self) -> float:
        return math.pi * self.ax_m * self.ay_m


@dataclass(frozen=True)
class ErrorStats:
    """A map's error against a truth over its known cells (heights in m)."""

    n_cells: int
    rms_m: float
    mean_m: float  # bias (map - truth)
    p95_abs_m: float
    max_abs_m: float
    share_within_2sigma: float
    median_sigma_m: float


@dataclass(frozen=True, eq=False)
class HeightMap:
    """Floor heights on a regular grid (module docstring); validated on construction (MapError)."""

    x0_m: float
    y0_m: float
    resolution_m: float
    height_m: FloatArray  # (ny, nx), NaN = unknown
    sigma_m: FloatArray  # (ny, nx) 1-sigma vertical, NaN exactly where height_m is NaN
    source: str

    def __post_init__(self) -> None:
        _check_scalar("x0_m", self.x0_m, MAX_COORD_M)
        _check_scalar("y0_m", self.y0_m, MAX_COORD_M)
        _check_scalar("resolution_m", self.resolution_m, MAX_RESOLUTION_M)
        if self.resolution_m < MIN_RESOLUTION_M:
            raise MapError("resolution_m", f"must be >= {MIN_RESOLUTION_M} m, got {self.resolution_m}")
        _check_layer("height_m", self.height_m)
        _check_layer("sigma_m", self.sigma_m)
        if self.sigma_m.shape != self.height_m.shape:
            raise MapError("sigma_m", f"shape {self.sigma_m.shape} differs from height_m's {self.height_m.shape}")
        if np.isinf(self.height_m).any():
            raise MapError("height_m", "infinite values (unknown is NaN)")
        known = ~np.isnan(self.height_m)
        if np.abs(self.height_m[known]).max(initial=0.0) > MAX_COORD_M:
            raise MapError("height_m", f"values beyond {MAX_COORD_M:g} m")
        s = self.sigma_m[known]
        if not np.isfinite(s).all() or (s <= 0).any():
            raise MapError("sigma_m", "must be finite and > 0 wherever height_m is known")
        if not np.isnan(self.sigma_m[~known]).all():
            raise MapError("sigma_m", "must be NaN where height_m is unknown")
        if not isinstance(self.source, str) or len(self.source) > MAX_SOURCE_CHARS:
            raise MapError("source", f"must be a str of at most {MAX_SOURCE_CHARS} characters")
        for name in ("height_m", "sigma_m"):  # a frozen map: consumers share it, none may edit it
            a = np.array(getattr(self, name), dtype=np.float64)
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    # --- geometry ------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        ny, nx = self.height_m.shape
        return int(ny), int(nx)

    def cell_centres(self) -> tuple[FloatArray, FloatArray]:
        """(x, y) of every cell centre, each (ny, nx)."""
        ny, nx = self.shape
        return np.meshgrid(self.x0_m + self.resolution_m * np.arange(nx), self.y0_m + self.resolution_m * np.arange(ny))

    def known(self) -> BoolArray:
        return np.asarray(~np.isnan(self.height_m))

    @classmethod
    def empty(cls, x0_m: float, y0_m: float, resolution_m: float, nx: int, ny: int, source: str) -> HeightMap:
        """A map that knows nothing yet."""
        _check_counts(nx, ny)
        nan = np.full((ny, nx), np.nan)
        return cls(x0_m, y0_m, resolution_m, nan, nan.copy(), source)

    # --- queries -------------------------------------------------------------------------------
    def sample(self, x: Any, y: Any) -> tuple[FloatArray, FloatArray]:
        """(z, sigma) at launch-frame points x, y (arrays or scalars, same shape): bilinear between
        the four surrounding cell centres where all four are known, else NaN (outside the grid too).
        sigma is interpolated linearly (a weighted mean of the four sigmas: not reduced by averaging,
        neighbouring cells' errors being correlated through the poses)."""
        xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if xa.shape != ya.shape:
            raise MapError("sample", f"x and y shapes differ: {xa.shape} vs {ya.shape}")
        ny, nx = self.shape
        fx = (xa - self.x0_m) / self.resolution_m
        fy = (ya - self.y0_m) / self.resolution_m
        inside = np.isfinite(fx) & np.isfinite(fy) & (fx >= 0) & (fy >= 0) & (fx <= nx - 1) & (fy <= ny - 1)
        fx = np.where(inside, fx, 0.0)
        fy = np.where(inside, fy, 0.0)
        c0 = np.minimum(np.floor(fx).astype(np.intp), max(nx - 2, 0))
        r0 = np.minimum(np.floor(fy).astype(np.intp), max(ny - 2, 0))
        c1, r1 = np.minimum(c0 + 1, nx - 1), np.minimum(r0 + 1, ny - 1)
        u, w = fx - c0, fy - r0
        wts = ((1 - u) * (1 - w), u * (1 - w), (1 - u) * w, u * w)
        idx = ((r0, c0), (r0, c1), (r1, c0), (r1, c1))
        z = sum(wt * self.height_m[i] for wt, i in zip(wts, idx, strict=True))
        s = sum(wt * self.sigma_m[i] for wt, i in zip(wts, idx, strict=True))
        z = np.where(inside, z, np.nan)  # NaN corners propagate through the sum
        s = np.where(inside & np.isfinite(z), s, np.nan)
        return np.asarray(z, dtype=float), np.asarray(s, dtype=float)

    def coverage(self, region: Ellipse | MaskFn) -> float:
        """Share of the region that is known. An Ellipse counts its whole area (cells off the grid
        are unknown): known cells inside / (area / resolution^2). A mask function mask(x, y) -> bool
        is evaluated at the cell centres: known cells inside / cells inside (0.0 if none inside)."""
        x, y = self.cell_centres()
        if isinstance(region, Ellipse):
            inside = region.contains(x, y)
            n_region = region.area_m2() / self.resolution_m**2
        else:
            inside = np.asarray(region(x, y), dtype=bool)
            if inside.shape != x.shape:
                raise MapError("region", f"mask shape {inside.shape} is not the grid's {x.shape}")
            n_region = float(inside.sum())
        if n_region <= 0:
            return 0.0
        return float(min(1.0, (inside & self.known()).sum() / n_region))

    def slope_rad(self) -> FloatArray:
        """Per-cell slope (rad from horizontal) from central differences; NaN where the cell or any
        of its four neighbours is unknown, and on the grid's edge."""
        h, r = self.height_m, self.resolution_m
        out = np.full(h.shape, np.nan)
        gx = (h[1:-1, 2:] - h[1:-1, :-2]) / (2 * r)
        gy = (h[2:, 1:-1] - h[:-2, 1:-1]) / (2 * r)
        out[1:-1, 1:-1] = np.arctan(np.hypot(gx, gy)) + 0.0 * h[1:-1, 1:-1]  # NaN centre propagates
        return out

    def roughness_m(self) -> FloatArray:
        """Per-cell roughness: RMS residual (m, 6 degrees of freedom) of the 3 x 3 cells around it
        from their least-squares plane; NaN where any of the nine is unknown, and on the edge."""
        h = self.height_m
        out = np.full(h.shape, np.nan)
        if min(h.shape) < 3:
            return out
        win = np.lib.stride_tricks.sliding_window_view(h, (3, 3))  # (ny-2, nx-2, 3, 3)
        d = np.array([-1.0, 0.0, 1.0])
        dy, dx = np.meshgrid(d, d, indexing="ij")
        mean = win.mean(axis=(-2, -1))
        ax = (win * dx).sum(axis=(-2, -1)) / (dx * dx).sum()  # the stencil is symmetric: the fit decouples
        ay = (win * dy).sum(axis=(-2, -1)) / (dy * dy).sum()
        res = win - mean[..., None, None] - ax[..., None, None] * dx - ay[..., None, None] * dy
        out[1:-1, 1:-1] = np.sqrt((res * res).sum(axis=(-2, -1)) / 6.0)
        return out

    def error_against(self, truth_fn: Callable[[FloatArray, FloatArray], FloatArray],
                      mask: BoolArray | None = None) -> ErrorStats:
        """Error of the known cells (optionally only where mask (ny, nx) is True) against truth_fn(x, y)
        at the cell centres. For tests and reports; n_cells 0 gives NaN statistics."""
        x, y = self.cell_centres()
        sel = self.known() if mask is None else self.known() & np.asarray(mask, dtype=bool)
        if not sel.any():
            nan = float("nan")
            return ErrorStats(0, nan, nan, nan, nan, nan, nan)
        err = self.height_m[sel] - np.asarray(truth_fn(x[sel], y[sel]), dtype=float)
        sig = self.sigma_m[sel]
        a = np.abs(err)
        return ErrorStats(
            n_cells=int(sel.sum()),
            rms_m=float(np.sqrt(np.mean(err * err))),
            mean_m=float(err.mean()),
            p95_abs_m=float(np.percentile(a, 95)),
            max_abs_m=float(a.max()),
            share_within_2sigma=float(np.mean(a <= 2.0 * sig)),
            median_sigma_m=float(np.median(sig)),
        )

    # --- building and fusing -------------------------------------------------------------------
    @classmethod
    def from_points(
        cls,
        points: Any,
        sigmas: Any,
        *,
        x0_m: float,
        y0_m: float,
        resolution_m: float,
        nx: int,
        ny: int,
        source: str,
        correlated_sigmas: Any = None,
        min_points: int = 2,
    ) -> HeightMap:
        """Bin points (N, 3) with independent vertical 1-sigmas (N,) into the grid given.

        A cell with at least min_points points gets the inverse-variance mean of their z and
        sigma^2 = max(1 / sum(w), t^2 * s^2 / (n - 1)) + mean(correlated^2), where s^2 is the
        weighted spread of the points about the mean and t Student's 1-sigma quantile with n - 1
        degrees of freedom (1.84 for two points, 1.0 for many): a cell whose points disagree
        (a boulder's edge, a mismatch) says so, and two points that agree by luck are not trusted
        as if they were twenty. correlated_sigmas (N,), e.g. the pose part of a stereo point's
        error, is added after the averaging: more points do not reduce it. Points off the grid are
        dropped. Fewer than min_points (>= 1) leaves the cell unknown.
        """
        _check_counts(nx, ny)
        p = np.asarray(points, dtype=float)
        s = np.asarray(sigmas, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise MapError("points", f"must be (N, 3), got {p.shape}")
        if s.shape != (p.shape[0],):
            raise MapError("sigmas", f"must be ({p.shape[0]},), got {s.shape}")
        if not np.isfinite(p).all():
            raise MapError("points", "non-finite values")
        if not (np.isfinite(s).all() and (s > 0).all()):
            raise MapError("sigmas", "must be finite and > 0")
        if correlated_sigmas is None:
            sc = np.zeros_like(s)
        else:
            sc = np.asarray(correlated_sigmas, dtype=float)
            if sc.shape != s.shape or not (np.isfinite(sc).all() and (sc >= 0).all()):
                raise MapError("correlated_sigmas", f"must be ({s.shape[0]},) finite and >= 0")
        if not (isinstance(min_points, int) and min_points >= 1):
            raise MapError("min_points", f"must be an int >= 1, got {min_points!r}")
        out = cls.empty(x0_m, y0_m, resolution_m, nx, ny, source)
        c = np.round((p[:, 0] - x0_m) / resolution_m)
        r = np.round((p[:, 1] - y0_m) / resolution_m)
        on = (c >= 0) & (c < nx) & (r >= 0) & (r < ny)
        if not on.any():
            return out
        cell = (r[on] * nx + c[on]).astype(np.intp)
        z, w, vc = p[on, 2], 1.0 / s[on] ** 2, sc[on] ** 2
        ncell = nx * ny
        n = np.bincount(cell, minlength=ncell).astype(float)
        sw = np.bincount(cell, w, minlength=ncell)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.bincount(cell, w * z, minlength=ncell) / sw
            spread2 = np.bincount(cell, w * (z - mean[cell]) ** 2, minlength=ncell) / sw  # weighted, population
            var_pts = 1.0 / sw
            dof = np.maximum(n - 1.0, 1.0)
            from scipy import stats  # here, not at the top: ~0.5 s of CPU every site_selector start paid

            t = stats.t.ppf(_ONE_SIGMA_P, dof)
            var_spread = np.where(n >= 2, t * t * spread2 / dof, 0.0)
            var_corr = np.bincount(cell, vc, minlength=ncell) / np.maximum(n, 1.0)
            var = np.maximum(var_pts, var_spread) + var_corr
        good = n >= min_points
        h = np.where(good, mean, np.nan).reshape(ny, nx)
        sig = np.where(good, np.sqrt(var), np.nan).reshape(ny, nx)
        return cls(x0_m, y0_m, resolution_m, h, sig, source)

    def merge(self, other: HeightMap) -> HeightMap:
        """self fused with other on self's grid (other resampled bilinearly at self's centres; what
        other knows beyond self's grid is not kept). Cells known in both: inverse-variance mean,
        sigma scaled by the Birge ratio sqrt(max(1, chi^2)), chi^2 = dz^2 / (s1^2 + s2^2). Cells
        known in one keep that one's height and sigma."""
        x, y = self.cell_centres()
        zo, so = other.sample(x, y)
        z1, s1 = self.height_m, self.sigma_m
        k1, k2 = self.known(), np.isfinite(zo)
        both = k1 & k2
        h = np.where(k1, z1, zo)
        s = np.where(k1, s1, so)
        if both.any():
            w1, w2 = 1.0 / s1[both] ** 2, 1.0 / so[both] ** 2
            zf = (w1 * z1[both] + w2 * zo[both]) / (w1 + w2)
            chi2 = (z1[both] - zo[both]) ** 2 / (s1[both] ** 2 + so[both] ** 2)
            h[both] = zf
            s[both] = np.sqrt(1.0 / (w1 + w2) * np.maximum(1.0, chi2))
        src = self.source if self.source == other.source else f"{self.source}+{other.source}"
        return HeightMap(self.x0_m, self.y0_m, self.resolution_m, h, s, src[:MAX_SOURCE_CHARS])

    # --- files ---------------------------------------------------------------------------------
    def to_npz(self, path: str | Path) -> None:
        """Write the map as an uncompressed .npz (no pickled objects: from_npz loads with
        allow_pickle=False)."""
        with open(path, "wb") as f:
            np.savez(
                f,
                format_version=np.int64(NPZ_FORMAT_VERSION),
                x0_m=np.float64(self.x0_m),
                y0_m=np.float64(self.y0_m),
                resolution_m=np.float64(self.resolution_m),
                height_m=np.ascontiguousarray(self.height_m, dtype=np.float64),
                sigma_m=np.ascontiguousarray(self.sigma_m, dtype=np.float64),
                source=np.str_(self.source),
            )

    @classmethod
    def from_npz(cls, path: str | Path) -> HeightMap:
        """Read a map written by to_npz. The file is untrusted: the members' headers (dtype, shape)
        are read and checked before any array is loaded (a header may claim 10^10 cells), then the
        values; any fault is a MapError naming the field ("file" when it is not an npz at all)."""
        p = Path(path)
        try:
            size = p.stat().st_size
        except OSError as exc:
            raise MapError("file", f"cannot read {p}: {exc.strerror}") from None
        max_bytes = 2 * 8 * MAX_CELLS_PER_SIDE**2 + (1 << 20)
        if size > max_bytes:
            raise MapError("file", f"{size} bytes exceeds the {max_bytes} a {MAX_CELLS_PER_SIDE}^2 map needs")
        headers = _npz_headers(p, max_bytes)
        for key in NPZ_KEYS:
            if key not in headers:
                raise MapError(key, "missing")
        extra = sorted(set(headers) - set(NPZ_KEYS))
        if extra:
            raise MapError(extra[0], "unexpected key")
        for key in ("format_version", "x0_m", "y0_m", "resolution_m"):
            kind = "i" if key == "format_version" else "f"
            _expect_header(key, headers[key], kind, 0)
        _expect_header("height_m", headers["height_m"], "f", 2)
        _expect_header("sigma_m", headers["sigma_m"], "f", 2)
        _expect_header("source", headers["source"], "U", 0)
        ny, nx = headers["height_m"][0]
        _check_counts(nx, ny, field="height_m")
        try:
            with np.load(p, allow_pickle=False) as data:
                arrays = {k: data[k] for k in NPZ_KEYS}
        except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
            raise MapError("file", f"unreadable: {exc}") from None
        version = int(arrays["format_version"])
        if version != NPZ_FORMAT_VERSION:
            raise MapError("format_version", f"{version} is not {NPZ_FORMAT_VERSION}")
        return cls(
            float(arrays["x0_m"]),
            float(arrays["y0_m"]),
            float(arrays["resolution_m"]),
            np.asarray(arrays["height_m"], dtype=np.float64),
            np.asarray(arrays["sigma_m"], dtype=np.float64),
            str(arrays["source"]),
        )


def _check_scalar(field: str, v: Any, bound: float) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
        raise MapError(field, f"must be a number, got {type(v).__name__}")
    if not math.isfinite(float(v)) or abs(float(v)) > bound:
        raise MapError(field, f"must be finite and within +-{bound:g}, got {v}")


def _check_counts(nx: Any, ny: Any, field: str = "grid") -> None:
    for name, n in (("nx", nx), ("ny", ny)):
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= MAX_CELLS_PER_SIDE:
            raise MapError(field, f"{name} must be an int in [1, {MAX_CELLS_PER_SIDE}], got {n!r}")


def _check_layer(field: str, a: Any) -> None:
    if not isinstance(a, np.ndarray) or a.dtype != np.float64:
        raise MapError(field, f"must be a float64 ndarray, got {getattr(a, 'dtype', type(a).__name__)}")
    if a.ndim != 2:
        raise MapError(field, f"must be 2-D (ny, nx), got shape {a.shape}")
    _check_counts(a.shape[1], a.shape[0], field=field)


def _npz_headers(p: Path, max_bytes: int) -> dict[str, tuple[tuple[int, ...], np.dtype[Any]]]:
    """key -> (shape, dtype) from each member's .npy header, without loading the data."""
    out: dict[str, tuple[tuple[int, ...], np.dtype[Any]]] = {}
    try:
        with zipfile.ZipFile(p) as z:
            infos = z.infolist()
            if len(infos) > 4 * len(NPZ_KEYS):
                raise MapError("file", f"{len(infos)} members: not a height map")
            for info in infos:
                key = info.filename.removesuffix(".npy")
                if info.file_size > max_bytes:
                    raise MapError(key, f"{info.file_size} bytes uncompressed exceeds {max_bytes}")
                with z.open(info) as f:
                    try:
                        version = np.lib.format.read_magic(f)
                        if version == (1, 0):
                            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
                        elif version == (2, 0):
                            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
                        else:
                            raise MapError(key, f"npy format {version} not supported")
                    except ValueError as exc:
                        raise MapError(key, f"bad npy header: {exc}") from None
                out[key] = (tuple(int(n) for n in shape), np.dtype(dtype))
    except zipfile.BadZipFile as exc:
        raise MapError("file", f"not an npz archive: {exc}") from None
    except OSError as exc:
        raise MapError("file", f"unreadable: {exc}") from None
    return out


def _expect_header(key: str, header: tuple[tuple[int, ...], np.dtype[Any]], kind: str, ndim: int) -> None:
    shape, dtype = header
    if dtype.hasobject:
        raise MapError(key, "holds Python objects (pickle): refused")
    if kind == "f" and dtype != np.float64:
        raise MapError(key, f"dtype must be float64, got {dtype}")
    if kind == "i" and dtype.kind not in "iu":
        raise MapError(key, f"dtype must be an integer, got {dtype}")
    if kind == "U" and (dtype.kind != "U" or dtype.itemsize > 4 * MAX_SOURCE_CHARS):
        raise MapError(key, f"must be a str of at most {MAX_SOURCE_CHARS} characters, got {dtype}")
    if len(shape) != ndim:
        raise MapError(key, f"must have {ndim} dimensions, got shape {shape}")
    if ndim == 2 and not all(1 <= n <= MAX_CELLS_PER_SIDE for n in shape):
        raise MapError(key, f"shape {shape} beyond {MAX_CELLS_PER_SIDE} x {MAX_CELLS_PER_SIDE} cells")
