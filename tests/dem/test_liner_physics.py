"""The engine's liner loads against their analytic counterparts, on small real LIGGGHTS runs.

Each test writes a purpose-built deck (numbers only, written by the test: nothing from a
case file) with the same stress module and dump the transfer deck uses
(``fix mesh/surface/stress ... wear finnie``, ``dump mesh/vtk ... stress stresscomponents
wear area``), runs ``liggghts`` on one process (a few seconds each) and reads the result
with :mod:`chutecli.analysis.liners`.  Gravity is off in all three, so the expected values
are exact momentum balances.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from chutecli.analysis.liners import liner_dump_files, read_liner_dump
from chutecli.geometry.mesh import TriMesh, extrude_xz, orient_facets, write_stl
from chutecli.physics.liner_loads import (
    arc_normal_pressure_pa,
    engine_finnie_impact_wear,
    finnie_angle_function,
    impact_normal_force_n,
)

pytestmark = [
    pytest.mark.dem,
    pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed (make setup installs it)"),
]

DIAMETER_M = 0.005
DENSITY = 1000.0
YOUNGS = 5e6


def _header(box, n_types: int, friction_pw: float, restitution: float, timestep_s: float) -> str:
    lo, hi = box
    mu = f"0.3 {friction_pw:g} {friction_pw:g} 0.3" if n_types == 2 else ""
    return f"""atom_style granular
atom_modify map array sort 0 0.0
boundary f f f
newton off
communicate single vel yes
units si
region domain block {lo[0]} {hi[0]} {lo[1]} {hi[1]} {lo[2]} {hi[2]} units box
create_box 2 domain
neighbor 0.002 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype {YOUNGS:g} {YOUNGS:g}
fix m2 all property/global poissonsRatio peratomtype 0.3 0.3
fix m3 all property/global coefficientRestitution peratomtypepair 2 {restitution:g} {restitution:g} {restitution:g} {restitution:g}
fix m4 all property/global coefficientFriction peratomtypepair 2 {mu}
fix m5 all property/global k_finnie peratomtypepair 2 1 1 1 1
pair_style gran model hertz tangential history
pair_coeff * *
timestep {timestep_s:g}
"""


def _run(directory: Path, deck: str) -> None:
    (directory / "post").mkdir(exist_ok=True)
    (directory / "dumps").mkdir(exist_ok=True)
    (directory / "in.test").write_text(deck)
    done = subprocess.run(["liggghts", "-in", "in.test"], cwd=directory, capture_output=True, text=True, errors="replace", timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]


def _plate(name: str, centre, half: float, n: int = 1) -> TriMesh:
    """A horizontal square plate, normals up, as n x n squares of two triangles."""
    edges = np.linspace(-half, half, n + 1)
    tris = []
    for i in range(n):
        for j in range(n):
            x0, x1, y0, y1 = edges[i], edges[i + 1], edges[j], edges[j + 1]
            a, b, c, d = [np.array([x, y, 0.0]) + centre for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]
            tris += [[a, b, c], [a, c, d]]
    return TriMesh(name, np.array(tris))


def write_jet_on_plate(directory: Path, direction: np.ndarray) -> TriMesh:
    """plate.stl (a 0.3 m square plate of 6 x 6 squares at the origin, normals up) and face.stl
    (the insertion face: a 30 mm square normal to the jet, 0.1 m up-stream of the plate's centre)."""
    plate = _plate("plate", np.zeros(3), 0.15, 6)
    write_stl(plate, directory / "plate.stl")
    centre = -0.1 * direction
    u = np.array([0.0, 1.0, 0.0]) * 0.015
    w = np.cross(direction, [0.0, 1.0, 0.0]) * 0.015
    face = TriMesh("face", np.array([[centre - u - w, centre + u - w, centre + u + w],
                                     [centre - u - w, centre + u + w, centre - u + w]]))
    write_stl(face, directory / "face.stl")
    return plate


def jet_insertion(mdot: float, speed: float, direction: np.ndarray) -> str:
    """Deck lines inserting the jet of 5 mm spheres through face.stl (:func:`write_jet_on_plate`)."""
    return f"""fix pt all particletemplate/sphere 15485863 atom_type 1 density constant {DENSITY:g} radius constant {DIAMETER_M / 2:g}
fix pdd all particledistribution/discrete 32452843 1 pt 1.0
fix face all mesh/surface/planar file face.stl type 2
fix ins all insert/stream seed 86028121 distributiontemplate pdd nparticles INF massrate {mdot:g} overlapcheck yes all_in yes &
    vel constant {speed * direction[0]:.9g} 0 {speed * direction[2]:.9g} insertion_face face extrude_length 0.015
fix integrate all nve/sphere
thermo_modify lost ignore"""


def test_single_impacts_follow_finnies_law_as_the_engine_integrates_it(tmp_path):
    """One frictionless sphere per plate at 2 m/s and angles 10-80 deg: the engine's wear per
    impact (wear x facet area summed over the plate) equals 2 m ∫ f(γ) |v| dv_n over the approach
    (:func:`engine_finnie_impact_wear`, Finnie's f with K = 2) to 3 % (the integral over a contact
    of ~100 time steps; first-order in Δt).  And the angle dependence: zero at normal incidence,
    largest of these angles at 45 deg, where Finnie's per-impact m v² f(α) peaks at 16.8 deg —
    the engine integrates f along the contact, so its angle law is not Finnie's own."""
    angles = [10, 20, 30, 45, 60, 80, 90]
    speed, gap = 2.0, 0.001
    r = DIAMETER_M / 2
    mass = DENSITY * math.pi * DIAMETER_M**3 / 6
    lines = []
    for j, alpha in enumerate(angles):
        y = 0.2 * j
        # binary STL (meshio, float32 corners): the real engine reads it, and the impacts below test it
        write_stl(_plate(f"plate{j}", np.array([0.0, y, 0.0]), 0.05), tmp_path / f"plate{j}.stl", binary=True)
        a = math.radians(alpha)
        vt, vn = speed * math.cos(a), speed * math.sin(a)
        # aimed to touch down at (0.02, y - 0.03), inside the plate's first triangle
        x0 = 0.02 - vt * gap / vn
        lines.append(f"fix plate{j} all mesh/surface/stress file plate{j}.stl type 2 wear finnie")
        lines.append(f"create_atoms 1 single {x0:.9g} {y - 0.03:.9g} {r + gap:.9g} units box")
        lines.append(f"set atom {j + 1} diameter {DIAMETER_M:g} density {DENSITY:g} vx {vt:.9g} vy 0 vz {-vn:.9g}")
    meshes = " ".join(f"plate{j}" for j in range(len(angles)))
    deck = _header(((-0.1, -0.1, -0.01), (0.3, 0.2 * len(angles), 0.1)), 2, 0.0, 0.5, 1e-6)
    deck += "\n".join(lines) + f"""
fix walls all wall/gran model hertz tangential history mesh n_meshes {len(angles)} meshes {meshes}
fix integrate all nve/sphere
thermo_modify lost ignore
run 1
""" + "\n".join(f"dump d{j} all mesh/vtk 12000 dumps/liners_plate{j}_*.vtk stress stresscomponents wear area plate{j}"
                for j in range(len(angles))) + "\nrun 12000 upto\n"
    _run(tmp_path, deck)
    engine = []
    for j, alpha in enumerate(angles):
        dump = read_liner_dump(liner_dump_files(tmp_path, f"plate{j}")[-1], f"plate{j}")
        engine.append(float((dump.wear_jm2 * dump.area_m2).sum()))
    expected = [engine_finnie_impact_wear(mass, speed, a) for a in angles]
    for alpha, got, want in zip(angles, engine, expected):
        if alpha == 90:
            assert got == pytest.approx(0.0, abs=1e-3 * max(expected))
        else:
            assert got == pytest.approx(want, rel=0.03), alpha
    assert angles[int(np.argmax(engine))] == 45
    finnie = mass * speed**2 * finnie_angle_function(angles)
    assert angles[int(np.argmax(finnie))] == 20  # Finnie's own, for contrast


def test_jet_on_a_plate_pushes_with_its_normal_momentum_flux(tmp_path):
    """A dilute jet (5 mm spheres, 0.05 kg/s, 3 m/s) meets a frictionless plate at 60 deg with a
    restitution of 0.06 (the engine wants more than 0.05), so that the stream stays on the plate as Roberts' impact model assumes
    (with e = 0.3 the particles sliding off after rebound are struck by the incoming ones and
    the mean rebound falls to about a third of e: no clean expectation).  The normal force, the
    engine's total over the plate averaged over every step of the last 0.15 s, equals the normal
    momentum flux (1 + e) ṁ v sin α to 5 % (the insertion meters its mass rate in batches of
    four; a rebound between none and e moves the expectation by e/2 = 3 %)."""
    mdot, speed, alpha, e = 0.05, 3.0, 60.0, 0.06
    a = math.radians(alpha)
    direction = np.array([math.cos(a), 0.0, -math.sin(a)])
    write_jet_on_plate(tmp_path, direction)
    steps_total, every = 40000, 500  # 0.4 s at 1e-5 s
    deck = _header(((-0.3, -0.2, -0.05), (0.3, 0.2, 0.2)), 2, 0.0, e, 1e-5) + f"""
fix plate all mesh/surface/stress file plate.stl type 2 wear finnie
fix walls all wall/gran model hertz tangential history mesh n_meshes 1 meshes plate
{jet_insertion(mdot, speed, direction)}
fix f all ave/time 1 {every} {every} f_plate[1] f_plate[2] f_plate[3] file post/force.txt
run {steps_total}
"""
    _run(tmp_path, deck)
    force = np.loadtxt(tmp_path / "post" / "force.txt", comments="#", ndmin=2)
    late = force[force[:, 0] > 0.25 / 1e-5]
    normal = -late[:, 3].mean()  # the plate's normal is +z: the particles push it down
    assert normal == pytest.approx(impact_normal_force_n(mdot, speed, alpha, e / 2), rel=0.05)
    assert abs(late[:, 1].mean()) < 0.05 * normal  # frictionless: no push along the plate beyond noise


def test_frictionless_arc_carries_the_centripetal_pressure(tmp_path):
    """A one-layer stream (5 mm spheres, 0.1 kg/s, 2 m/s, 60 mm wide) runs onto a frictionless
    arc of R = 0.3 m (a quarter circle after a straight lead-in): over the arc's middle half,
    the width-summed normal force per unit arc length is ṁ v / R (:func:`arc_normal_pressure_pa`
    times the width; no gravity), to within 3 standard errors of the mean of the time samples
    plus 5 % (the facetted arc's edges take a little speed and the insertion is metered in batches)."""
    mdot, speed, radius, width = 0.1, 2.0, 0.3, 0.06
    theta = np.radians(np.linspace(0.0, 90.0, 46))
    lead = np.array([[-0.25, -radius]])
    # the arc from the bottom (0, -R) turning up to (R, 0); the stream runs on its inside
    arc_xz = np.column_stack([radius * np.sin(theta), -radius * np.cos(theta)])
    strip = orient_facets(extrude_xz("arc", np.vstack([lead, arc_xz]), width / 2), lambda c: -c * [1, 0, 1])
    write_stl(strip, tmp_path / "arc.stl")
    r = DIAMETER_M / 2
    face = TriMesh("face", np.array([[[-0.2, -width / 2 + r, -radius + 1.05 * r], [-0.2, width / 2 - r, -radius + 1.05 * r],
                                      [-0.2, width / 2 - r, -radius + 1.6 * r]],
                                     [[-0.2, -width / 2 + r, -radius + 1.05 * r], [-0.2, width / 2 - r, -radius + 1.6 * r],
                                      [-0.2, -width / 2 + r, -radius + 1.6 * r]]]))
    write_stl(face, tmp_path / "face.stl")
    steps, every = 35000, 250  # 0.35 s at 1e-5 s; the stream reaches the arc's end by ~0.3 s... see below
    deck = _header(((-0.3, -0.1, -0.35), (0.35, 0.1, 0.2)), 2, 0.0, 0.3, 1e-5) + f"""
fix arc all mesh/surface/stress file arc.stl type 2 wear finnie
fix walls all wall/gran model hertz tangential history mesh n_meshes 1 meshes arc
fix pt all particletemplate/sphere 15485863 atom_type 1 density constant {DENSITY:g} radius constant {r:g}
fix pdd all particledistribution/discrete 32452843 1 pt 1.0
fix face all mesh/surface/planar file face.stl type 2
fix ins all insert/stream seed 86028121 distributiontemplate pdd nparticles INF massrate {mdot:g} overlapcheck yes all_in yes &
    vel constant {speed:g} 0 0 insertion_face face extrude_length 0.01
fix integrate all nve/sphere
thermo_modify lost ignore
run 1
dump d all mesh/vtk {every} dumps/liners_arc_*.vtk stress stresscomponents wear area arc
run {steps} upto
"""
    _run(tmp_path, deck)
    dumps = [read_liner_dump(p, "arc") for p in liner_dump_files(tmp_path, "arc")]
    dumps = [d for d in dumps if d.step * 1e-5 >= 0.25]  # the stream has run the whole arc by 0.2 s
    assert len(dumps) >= 30
    centres = dumps[0].triangles.mean(axis=1)
    phi = np.degrees(np.arctan2(centres[:, 0], -centres[:, 2]))  # 0 at the bottom, 90 at the top end
    on_arc = (centres[:, 0] > 0) & (phi > 22.5) & (phi < 67.5)
    length = radius * math.radians(67.5 - 22.5)
    # normal force per unit arc length, per dump: the facets' normal stress x area summed, over the length
    line_load = np.array([(d.normal_pa * d.area_m2)[on_arc].sum() / length for d in dumps])
    expected = float(arc_normal_pressure_pa(mdot, speed, radius, width)) * width  # = ṁ v / R
    se = line_load.std(ddof=1) / math.sqrt(len(line_load))
    assert abs(line_load.mean() - expected) <= 3 * se + 0.05 * expected, (line_load.mean(), expected, se)


def test_belt_centring_offset_zero_for_a_centred_feed_and_signed_for_an_offset_one(tmp_path):
    """Two 1 m belts side by side at 2 m/s (gravity on, friction 0.5), each fed 0.05 kg/s of
    8 mm spheres dropped 40 mm onto it from a 40 mm square: one centred on its belt, one 50 mm
    to the left of travel (+y).  :func:`chutecli.analysis.belt_load.belt_load` over the last
    0.4 s gives the centred belt's offset within 3 standard errors (spread / √particles) of 0,
    and the other's positive by more than 3 standard errors and no more than 50 mm + 3 standard
    errors: the spheres bounce and roll sideways (spread ~40 mm) and those past the nearer
    edge fall off, which pulls the centroid in towards the centre line."""
    from chutecli.analysis.belt_load import BeltFrame, belt_load
    from chutecli.dem.dumps import read_series

    d, speed = 0.008, 2.0
    belts = {"centred": (0.0, 0.0), "offset": (0.4, 0.05)}  # belt centre y, feed offset from it
    deck_meshes, inserts = [], []
    for j, (name, (yc, dy)) in enumerate(belts.items()):
        strip = orient_facets(extrude_xz(f"belt_{name}", np.array([[-0.1, 0.0], [0.9, 0.0]]), 0.1), (0, 0, 1))
        strip = TriMesh(strip.name, strip.triangles + [0.0, yc, 0.0])
        write_stl(strip, tmp_path / f"belt_{name}.stl")
        y0 = yc + dy
        face = TriMesh("face", np.array([[[0.0, y0 - 0.02, 0.04], [0.04, y0 - 0.02, 0.04], [0.04, y0 + 0.02, 0.04]],
                                         [[0.0, y0 - 0.02, 0.04], [0.04, y0 + 0.02, 0.04], [0.0, y0 + 0.02, 0.04]]]))
        face = orient_facets(face, (0, 0, -1))
        write_stl(face, tmp_path / f"face_{name}.stl")
        deck_meshes.append(f"fix belt_{name} all mesh/surface file belt_{name}.stl type 2 surface_vel {speed:g} 0 0")
        inserts.append(f"fix face_{name} all mesh/surface/planar file face_{name}.stl type 2\n"
                       f"fix ins_{name} all insert/stream seed {[86028121, 86028157][j]} distributiontemplate pdd nparticles INF "
                       f"massrate 0.05 overlapcheck yes all_in yes vel constant 0 0 -0.5 insertion_face face_{name} extrude_length 0.024")
    deck = _header(((-0.15, -0.15, -0.05), (0.95, 0.55, 0.1)), 2, 0.5, 0.5, 2e-5).replace(
        "coefficientFriction peratomtypepair 2 0.3 0.5 0.5 0.3", "coefficientFriction peratomtypepair 2 0.5 0.5 0.5 0.5")
    deck += "fix gravity all gravity 9.81 vector 0 0 -1\n" + "\n".join(deck_meshes) + f"""
fix walls all wall/gran model hertz tangential history mesh n_meshes 2 meshes belt_centred belt_offset
fix pt all particletemplate/sphere 15485863 atom_type 1 density constant {DENSITY:g} radius constant {d / 2:g}
fix pdd all particledistribution/discrete 32452843 1 pt 1.0
""" + "\n".join(inserts) + """
fix integrate all nve/sphere
thermo_modify lost ignore
run 1
dump dmp all custom 1250 dumps/particles_*.dump id x y z vx vy vz radius mass
run 50000 upto
"""
    _run(tmp_path, deck)
    frames = [f for f in read_series(tmp_path / "dumps") if f.timestep * 2e-5 >= 0.6]
    assert len(frames) >= 15
    results = {}
    for name, (yc, dy) in belts.items():
        belt = BeltFrame(np.array([-0.1, yc, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), 1.0, 0.2,
                         speed, yc)
        results[name] = belt_load(frames, belt, d)
    centred, offset = results["centred"], results["offset"]
    assert abs(centred.centroid_offset_m) <= 3 * centred.centroid_offset_se_m + 1e-4
    assert 3 * offset.centroid_offset_se_m < offset.centroid_offset_m <= 0.05 + 3 * offset.centroid_offset_se_m
