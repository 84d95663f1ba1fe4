"""Named layouts of the state and input vectors (the only place that knows indices).

State x (18), frames and units:

========  ====  ==================================================================
block     size  meaning
========  ====  ==================================================================
``p``     3     position, NED, m (north, east, down)
``v``     3     ground velocity, NED, m/s
``R``     9     body(FRD)-to-NED rotation, columns r_x, r_y, r_z stacked (column-major)
``omega`` 3     body rates p, q, r about FRD axes, rad/s
========  ====  ==================================================================

Input u (4): ``delta_t`` throttle in [0, 1]; ``delta_e``, ``delta_a``, ``delta_r`` surface
deflections in rad with Beard & McLain signs.

Everything else addresses vectors through :data:`STATE` and :data:`INPUT`; the layouts work on
NumPy arrays (last axis) and on CasADi column vectors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Layout:
    """An ordered set of named blocks with element names (for weights, bounds and logs)."""

    blocks: tuple[tuple[str, tuple[str, ...]], ...]

    @property
    def size(self) -> int:
        return sum(len(el) for _, el in self.blocks)

    @property
    def block_names(self) -> tuple[str, ...]:
        return tuple(b for b, _ in self.blocks)

    @property
    def element_names(self) -> tuple[str, ...]:
        return tuple(e for _, el in self.blocks for e in el)

    def __post_init__(self):
        slices, start = {}, 0
        for name, el in self.blocks:
            slices[name] = slice(start, start + len(el))
            start += len(el)
        object.__setattr__(self, "_slices", slices)

    def slice(self, block: str) -> slice:
        try:
            return self._slices[block]
        except KeyError:
            raise KeyError(f"no block '{block}' in layout {self.block_names}") from None

    def index(self, element: str) -> int:
        try:
            return self.element_names.index(element)
        except ValueError:
            raise KeyError(f"no element '{element}' in layout {self.element_names}") from None

    def get(self, vec, block: str):
        """The block of ``vec`` (NumPy: last axis; CasADi: rows)."""
        s = self.slice(block)
        if isinstance(vec, np.ndarray):
            return vec[..., s]
        return vec[s]

    def vector(self, fill: float = 0.0, **blocks) -> np.ndarray:
        """A NumPy vector from named blocks (missing blocks are ``fill``)."""
        out = np.full(self.size, float(fill))
        for name, value in blocks.items():
            out[self.slice(name)] = np.asarray(value, dtype=float).ravel()
        return out

    def from_elements(self, values: dict[str, float], default: float = 0.0) -> np.ndarray:
        """A vector from per-element values (unknown names are errors)."""
        out = np.full(self.size, float(default))
        for k, v in values.items():
            out[self.index(k)] = v
        return out


STATE = Layout((
    ("p", ("north", "east", "down")),
    ("v", ("vn", "ve", "vd")),
    ("R", ("R_xn", "R_xe", "R_xd", "R_yn", "R_ye", "R_yd", "R_zn", "R_ze", "R_zd")),
    ("omega", ("p", "q", "r")),
))

INPUT = Layout((
    ("delta_t", ("delta_t",)),
    ("delta_e", ("delta_e",)),
    ("delta_a", ("delta_a",)),
    ("delta_r", ("delta_r",)),
))

NX = STATE.size
NU = INPUT.size
NW = 3  # wind (NED, m/s)


def rotation_from_state(x: np.ndarray) -> np.ndarray:
    """R (body-to-NED, (..., 3, 3)) from a state vector (columns are stacked in x)."""
    r = np.asarray(x)[..., STATE.slice("R")]
    return np.swapaxes(r.reshape(r.shape[:-1] + (3, 3)), -1, -2)


def rotation_to_block(R: np.ndarray) -> np.ndarray:
    """The 9-element state block (columns stacked) of R (..., 3, 3)."""
    R = np.asarray(R)
    return np.swapaxes(R, -1, -2).reshape(R.shape[:-2] + (9,))


def make_state(p, v, R, omega) -> np.ndarray:
    """A state vector from position (NED, m), velocity (NED, m/s), R (body-to-NED), ω (rad/s)."""
    return STATE.vector(p=p, v=v, R=rotation_to_block(R), omega=omega)


_NEAR_ORTHOGONAL = 1e-4  # max |RᵀR − I| under which the Newton-Schulz iteration is used
_ORTHOGONAL_TOL = 1e-15
_EYE3 = np.eye(3)


def orthonormalize(x: np.ndarray) -> np.ndarray:
    """Project the rotation block of x back onto SO(3): the nearest rotation, U·Vᵀ of R's SVD.

    A single state whose R is near a rotation (|RᵀR − I| ≤ 1e-4, as after an integrator step)
    converges to the same polar factor by the Newton-Schulz iteration R ← R(3I − RᵀR)/2 (each
    step squares the error: 1e-8 → 1e-16), a few 3×3 products instead of an SVD."""
    R = rotation_from_state(x)
    y = np.array(x, dtype=float, copy=True)
    if R.ndim == 2:
        RtR = R.T @ R
        err = float(np.abs(RtR - _EYE3).max())
        if err <= _NEAR_ORTHOGONAL:
            for _ in range(4):
                if err <= _ORTHOGONAL_TOL:
                    break
                R = R @ (1.5 * _EYE3 - 0.5 * RtR)
                RtR = R.T @ R
                err = float(np.abs(RtR - _EYE3).max())
            y[STATE.slice("R")] = rotation_to_block(R)
            return y
    U, _, Vt = np.linalg.svd(R)
    y[..., STATE.slice("R")] = rotation_to_block(U @ Vt)
    return y
