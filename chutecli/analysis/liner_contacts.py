"""Impact-rate and residence maps of the liners, from the engine's per-contact output.

What the engine gives (LIGGGHTS 3.8 ``compute wall/gran/local id vel force``, dumped with
``dump local`` into ``dumps/liner_contacts.txt``): at each sampled step, one row per
particle-wall contact with the mesh's index in the wall fix, the facet and particle ids, the
particle's velocity and the contact force.  The deck samples every few steps, twice within
the shortest expected impact (the Hertz contact time at the fastest speed), over the last
:data:`chutecli.dem.deck.IMPACT_WINDOW_S` of the run; the compute re-evaluates the contacts
of the sampled step without changing forces or contact histories (``post_force_pgl``,
``computeflag`` 0, in ``src/fix_wall_gran.cpp``).

What this module makes of it, per liner facet, over the samples inside the steady window:

* **impacts**: contacts of a particle with a liner mesh that were absent at the previous
  sample, counted at the facet of their first sample (a particle sliding on from one facet to
  the next is the same contact, not a new impact); the first sample starts no impact.
  ``impact_rate_hz_m2`` is impacts per second per m² of facet.  Limits: two contacts of one
  particle less than one sample interval apart merge into one (a chattering particle's impacts
  are undercounted), and a contact shorter than the interval can fall between samples (the
  interval is half the Hertz time at the fastest speed the deck expects, so only faster
  impacts than that).
* **residence** (``residence_s``): the mean time a particle stays in contact with the facet
  once it arrives, by Little's law, W = L / λ: L the mean number of particles in contact
  with it over the samples, λ the rate at which particles arrive on it (new facet-particle
  pairs, impacts and slides from a neighbour alike).  Infinite where particles are in
  contact but none arrives in the window (a particle resting there throughout).  Steady
  flow is assumed; the window is short (at most 0.2 s), so residences of that order are
  poorly resolved and longer ones are only "longer than the window".
* ``contacts_mean``: L, the mean number of particles in contact with the facet.  Per liner the
  summary adds the mean number of distinct particles in contact with it and, by Little's law
  over the whole liner, the mean duration of a contact from its impact on
  (``mean_contact_duration_s``).
* **contact speed** (``contact_speed_mps``): the mean speed of the particles in contact with
  it, over the samples (a slow layer builds up).

The build-up risk: the share of each liner's area whose residence exceeds each of
:data:`RESIDENCE_LIMITS_S`, and whose contact speed is below :data:`SLOW_LAYER_MPS` (among
facets with contacts).  This is the map of where particles stay; whether they stay for good
depends on the cohesion (``dem.cohesion_energy_density_jm3``) the run was made with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional

import numpy as np
import pandas as pd

from chutecli.dem.deck import CONTACT_COLUMNS, LINER_CONTACT_FILE
from chutecli.dem.manifest import RunManifest
from chutecli.errors import RunError

#: Residence limits the build-up summary reports area shares for [s].
RESIDENCE_LIMITS_S = (0.05, 0.1)
#: Below this mean contact speed a facet carries a slow layer [m/s].
SLOW_LAYER_MPS = 0.1
#: Fewest contact samples in the steady window for a map.
MIN_CONTACT_SAMPLES = 10
#: Columns added to ``liners.csv``.
CONTACT_MAP_COLUMNS = ("impacts", "impact_rate_hz_m2", "contacts_mean", "residence_s", "contact_speed_mps")


def iter_contact_samples(path: str | Path) -> Iterator[tuple[int, np.ndarray]]:
    """The samples of a ``dump local`` file: (step, rows × len(CONTACT_COLUMNS)) in file order.

    Raises
    ------
    RunError
        A sample is truncated or its rows are not numbers.
    """
    path = Path(path)
    ncol = len(CONTACT_COLUMNS)
    try:
        handle = path.open("r", encoding="ascii", errors="replace")
    except OSError as exc:
        raise RunError(path, f"unreadable contact dump ({exc})") from None
    with handle:
        while True:
            line = handle.readline()
            if not line:
                return
            if not line.startswith("ITEM: TIMESTEP"):
                continue
            try:
                step = int(handle.readline())
                handle.readline()  # ITEM: NUMBER OF ENTRIES
                n = int(handle.readline())
                for _ in range(4):  # ITEM: BOX BOUNDS and its three lines
                    handle.readline()
                header = handle.readline()
                if not header.startswith("ITEM: ENTRIES"):
                    raise ValueError("no ENTRIES header")
                text = "".join(handle.readline() for _ in range(n))
                rows = np.array(text.split(), dtype=float).reshape(n, ncol) if n else np.zeros((0, ncol))
            except ValueError as exc:
                raise RunError(path, f"damaged contact sample ({exc}); expected {ncol} numbers per contact") from None
            yield step, rows


@dataclass
class ContactMaps:
    """Per-facet impact rate, residence and contact speed of the liners (rows of ``liners.csv``)."""

    #: Indexed like the liner facets: mesh, facet, then CONTACT_MAP_COLUMNS.
    facets: pd.DataFrame
    window_s: tuple[float, float]
    samples: int
    interval_s: float
    summary_by_mesh: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {
            "window_s": list(self.window_s), "samples": self.samples, "sample_interval_s": self.interval_s,
            "residence_limits_s": list(RESIDENCE_LIMITS_S), "slow_layer_mps": SLOW_LAYER_MPS,
            "meshes": self.summary_by_mesh,
            "method": ("compute wall/gran/local sampled every few steps: impacts = new particle-mesh contacts, "
                       "residence = Little's law (mean contacts / arrival rate) per facet"),
        }


def reduce_contacts(directory: str | Path, manifest: RunManifest, liner_facets: pd.DataFrame,
                    steady_from_s: float, steady_to_s: float) -> Optional[ContactMaps]:
    """The contact maps of a run over the part of its contact dump inside the steady window.

    ``liner_facets``: the liner rows (``mesh``, ``facet``, ``area_m2``) the maps are laid on.
    None for a run without a contact dump (older runs) or with fewer than MIN_CONTACT_SAMPLES
    samples in the window.
    """
    path = Path(directory) / LINER_CONTACT_FILE
    if not path.is_file() or not manifest.wall_meshes or not manifest.impact_every:
        return None
    return contact_maps(path, manifest.wall_meshes, manifest.timestep_s, manifest.impact_every, liner_facets,
                        steady_from_s, steady_to_s)


def contact_maps(path: Path, wall_meshes: list[str], timestep_s: float, sample_every: int,
                 liner_facets: pd.DataFrame, from_s: float, to_s: float) -> Optional[ContactMaps]:
    """:func:`reduce_contacts` on a contact dump ``path`` whose mesh index counts ``wall_meshes``,
    sampled every ``sample_every`` steps of ``timestep_s``, over [from_s, to_s]."""
    dt = timestep_s
    steady_from_s, steady_to_s = from_s, to_s
    index = {name: i for i, name in enumerate(wall_meshes)}
    liners = [m for m in dict.fromkeys(liner_facets["mesh"]) if m in index]
    offsets, n_total = {}, 0
    for mesh in liners:
        offsets[index[mesh]] = n_total
        n_total += int((liner_facets["mesh"] == mesh).sum())
    liner_index = np.full(len(wall_meshes), -1)
    facet_count = np.zeros(len(wall_meshes), dtype=np.int64)
    for i, off in offsets.items():
        liner_index[i] = off
        facet_count[i] = int((liner_facets["mesh"] == wall_meshes[i]).sum())
    impacts = np.zeros(n_total)
    arrivals = np.zeros(n_total)
    occupancy = np.zeros(n_total)
    speed_sum = np.zeros(n_total)
    # distinct particles in contact with each liner mesh, summed over the samples (a particle on
    # an edge is in contact with two facets but is one contact)
    mesh_contacts = np.zeros(len(wall_meshes))
    previous_contacts: Optional[np.ndarray] = None
    previous_pairs: Optional[np.ndarray] = None
    samples, first_step, last_step = 0, None, None
    for step, rows in iter_contact_samples(path):
        t = step * dt
        if t < steady_from_s - 0.5 * dt or t > steady_to_s + 0.5 * dt:
            continue
        mesh = rows[:, 0].astype(int)
        keep = (mesh >= 0) & (mesh < len(liner_index))
        keep[keep] = liner_index[mesh[keep]] >= 0
        rows, mesh = rows[keep], mesh[keep]
        facet = rows[:, 1].astype(np.int64)
        if np.any((facet < 0) | (facet >= facet_count[mesh])):
            raise RunError(path, f"a contact at step {step} names a facet the liner mesh does not have")
        row = liner_index[mesh] + facet
        particle = rows[:, 2].astype(np.int64)
        contact = mesh.astype(np.int64) * (1 << 40) + particle  # a particle on a liner mesh
        pair = row * (1 << 40) + particle  # a particle on a facet
        np.add.at(mesh_contacts, np.unique(contact) >> 40, 1.0)
        np.add.at(occupancy, row, 1.0)
        np.add.at(speed_sum, row, np.linalg.norm(rows[:, 3:6], axis=1))
        if previous_contacts is not None:
            new_contact = ~np.isin(contact, previous_contacts)
            # one impact per new contact, at its first facet (a contact on an edge is on two facets)
            _, first = np.unique(contact[new_contact], return_index=True)
            np.add.at(impacts, row[new_contact][first], 1.0)
            np.add.at(arrivals, row[~np.isin(pair, previous_pairs)], 1.0)
        previous_contacts, previous_pairs = contact, pair
        samples += 1
        first_step = step if first_step is None else first_step
        last_step = step
    if samples < MIN_CONTACT_SAMPLES:
        return None
    span_s = (last_step - first_step) * dt  # the time the impacts and arrivals are counted over
    area = liner_facets["area_m2"].to_numpy(dtype=float)[:n_total]
    mean_contacts = occupancy / samples
    with np.errstate(divide="ignore", invalid="ignore"):
        arrival_rate = arrivals / span_s
        residence = np.where(mean_contacts > 0, mean_contacts / arrival_rate, np.nan)
        speed = np.where(occupancy > 0, speed_sum / occupancy, np.nan)
    frame = liner_facets[["mesh", "facet"]].iloc[:n_total].reset_index(drop=True).copy()
    frame["impacts"] = impacts.astype(int)
    frame["impact_rate_hz_m2"] = impacts / span_s / area
    frame["contacts_mean"] = mean_contacts
    frame["residence_s"] = residence
    frame["contact_speed_mps"] = speed
    maps = ContactMaps(frame, (first_step * dt, last_step * dt), samples, sample_every * dt)
    maps.summary_by_mesh = {}
    for m in liners:
        entry = _mesh_summary(frame[frame["mesh"] == m], liner_facets[liner_facets["mesh"] == m])
        contacts = mesh_contacts[index[m]] / samples
        entry["mean_contacts"] = float(contacts)
        # Little's law on the whole liner: the mean duration of a contact from its impact on
        entry["mean_contact_duration_s"] = float(contacts * span_s / entry["impacts"]) if entry["impacts"] else None
        maps.summary_by_mesh[m] = entry
    return maps


def _mesh_summary(rows: pd.DataFrame, facets: pd.DataFrame) -> dict:
    area = facets["area_m2"].to_numpy(dtype=float)
    total = float(area.sum())
    i = int(np.argmax(rows["impact_rate_hz_m2"].to_numpy())) if len(rows) else 0
    peak = facets.iloc[i]
    residence = rows["residence_s"].to_numpy(dtype=float)
    speed = rows["contact_speed_mps"].to_numpy(dtype=float)
    touched = np.isfinite(speed)
    return {
        "impacts": int(rows["impacts"].sum()),
        "peak_impact_rate_hz_m2": float(rows["impact_rate_hz_m2"].iloc[i]) if len(rows) else 0.0,
        "peak_impact_theta_deg": _finite(peak.get("theta_deg")), "peak_impact_y_m": _finite(peak.get("y_m")),
        "area_share_residence_over": {f"{limit:g}": float(area[np.nan_to_num(residence, nan=0.0) > limit].sum() / total)
                                      for limit in RESIDENCE_LIMITS_S},
        "area_share_slow_layer": float(area[touched & (speed < SLOW_LAYER_MPS)].sum() / total),
        "area_share_in_contact": float(area[touched].sum() / total),
    }


def _finite(value) -> Optional[float]:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None
