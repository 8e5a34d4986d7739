"""Coarse-graining rules: what a parcel k times the particle diameter keeps and scales.

LIGGGHTS-PUBLIC 3.8 (the Debian package) reads no coarse-graining factor: its
``coarsegraining`` command is absent (``Unknown command``) and ``Force::setCG`` is
never called, so ``force->cg()`` stays 1 (docs/coarse-graining.md).  chute applies the
rules below in the deck.  The rules are those of the literature, for a Hertz contact
with tangential history, sliding friction and a rolling torque proportional to the
normal force [1]_ [2]_ [3]_ [4]_:

* kept: particle density, sliding friction, restitution, Young's modulus and Poisson
  ratio (Hertz' contact is self-similar at constant E: overlap, force per contact
  area and the restitution all scale with the parcel, which is the energy-density
  conservation of [1]_; a linear spring would need k_n x k), the terminal velocity
  of air drag (drag is applied per unit mass);
* kept as a coefficient, scaled as a length: the rolling resistance.  LIGGGHTS'
  rolling models apply a torque mu_r R* F_n, so the rolling-resistance length
  mu_r R* grows with the parcel, and mu_r itself is unchanged [2]_ [4]_;
* scaled: the cohesion energy density of SJKR by k (its force goes with the contact
  area ~ k^2, the weight with k^3: the Bond number is kept) [3]_;
* conserved: the mass rate (``insert/stream massrate``), hence the parcel count
  falls as k^-3;
* from the parcel: the time step (Rayleigh time ~ radius, so k times longer), the
  neighbour skin and bin size, the insertion volume.

The geometry (facet tolerance) and the analysis lengths (liner-layer thickness,
envelope bins) stay in the physical particle's size so that tables compare across k.

References
----------
.. [1] Bierwisch, C., Kraft, T., Riedel, H. & Moseler, M. (2009). Three-dimensional
   discrete element models for the granular statics and dynamics of powders in
   cavity filling. J. Mech. Phys. Solids 57, 10-31.
.. [2] Radl, S., Radeke, C., Khinast, J. G. & Sundaresan, S. (2011). Parcel-based
   approach for the simulation of gas-particle flows. 8th Int. Conf. CFD in Oil & Gas,
   Metallurgical and Process Industries, Trondheim.
.. [3] Nasato, D. S., Goniva, C., Pirker, S. & Kloss, C. (2015). Coarse graining for
   large-scale DEM simulations of particle flow - an investigation on contact and
   cohesion models. Procedia Engineering 102, 1484-1490.
.. [4] Queteschiner, D., Lichtenegger, T., Pirker, S. & Schneiderbauer, S. (2018).
   Multi-level coarse-grain model of the DEM. Powder Technology 338, 614-624.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _check(k: float) -> float:
    k = float(k)
    if not k >= 1.0:
        raise ValueError(f"coarse-graining factor must be >= 1, got {k!r}")
    return k


def parcel_diameters(diameters_m: ArrayLike, k: float) -> NDArray[np.float64]:
    """Parcel diameters [m]: k times each particle diameter (k >= 1).

    >>> parcel_diameters([0.00465], 2.0).round(5).tolist()
    [0.0093]
    """
    return _check(k) * np.asarray(diameters_m, dtype=float)


def cohesion_energy_density(energy_density_jm3: float, k: float) -> float:
    """SJKR cohesion energy density of a parcel [J/m^3]: k times the particle's (Bond number kept).

    >>> cohesion_energy_density(1000.0, 3.0)
    3000.0
    """
    return _check(k) * float(energy_density_jm3)


def rolling_friction(coefficient: float, k: float) -> float:
    """Rolling-friction coefficient of a parcel [-]: unchanged; torque mu_r R* F_n scales with R*.

    >>> rolling_friction(0.222, 2.0)
    0.222
    """
    _check(k)
    return float(coefficient)


@dataclass(frozen=True)
class AnalysisLengths:
    """Lengths of the reduction, set in the physical particle's size [m].

    layer_m : a sample is in the liner layer when its *surface* is within half a
        physical diameter of the liner, i.e. its centre within ``parcel radius + d/2``
        of the arc (one diameter at k = 1, the paper's layer)
    near_m : a particle has met a surface when its centre is within this of the arc
        (``parcel radius + 1.5 d``; 2 d at k = 1)
    edge_offset_m : the envelope's edges are the centres of the outermost physical
        particles: a parcel centre minus (lower) or plus (upper) ``parcel radius - d/2``
        (0 at k = 1)
    physical_diameter_m : the physical particle diameter d
    """

    layer_m: float
    near_m: float
    edge_offset_m: float
    physical_diameter_m: float


def analysis_lengths(physical_diameter_m: float, parcel_diameter_m: float) -> AnalysisLengths:
    """The reduction's lengths for parcels of ``parcel_diameter_m`` standing for particles of ``physical_diameter_m``.

    >>> a = analysis_lengths(0.00465, 0.00465)
    >>> round(a.layer_m, 5), round(a.near_m, 5), a.edge_offset_m
    (0.00465, 0.0093, 0.0)
    """
    d, dp = float(physical_diameter_m), float(parcel_diameter_m)
    if not (d > 0 and dp >= d * (1 - 1e-9)):
        raise ValueError(f"parcel diameter {dp!r} must be >= the physical diameter {d!r} > 0")
    return AnalysisLengths(layer_m=dp / 2 + d / 2, near_m=dp / 2 + 1.5 * d, edge_offset_m=max(0.0, (dp - d) / 2),
                           physical_diameter_m=d)
