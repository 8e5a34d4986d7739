"""Write the bad-input corpus: one case file per class of bad input, each the paper's
hood case (cases/uow_hood_2mps_5tph.yaml) with one thing wrong, and expected.tsv with
the one-line message ``chute check`` must print for it (after ``Error: <file>: ``).

Run from the repository root after changing a class:  python tests/data/bad/make_corpus.py
"""

from __future__ import annotations

import copy
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
BASE = yaml.safe_load((HERE.parents[2] / "cases" / "uow_hood_2mps_5tph.yaml").read_text())
BASE["recordings"] = [{"zone": "hood", "file": "recordings/table2_5tph.csv"}]


def changed(*pairs):
    data = copy.deepcopy(BASE)
    for dotted, value in pairs:
        *parents, last = dotted.split(".")
        node = data
        for p in parents:
            node = node.setdefault(p, {})
        if value is DELETE:
            del node[last]
        else:
            node[last] = value
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


DELETE = object()
NUMBER = "feed_conveyor.belt_speed_mps"

#: (file name, case text, expected message after "Error: <file>: ")
CLASSES = [
    ("nan_number.yaml", changed(("hood.radius_m", float("nan"))), "hood.radius_m: expected a finite number, got nan"),
    ("inf_number.yaml", changed(("hood.radius_m", float("inf"))), "hood.radius_m: expected a finite number, got inf"),
    ("huge_number.yaml", changed(("spoon.width_m", 1e308)), "spoon.width_m: expected a value less than or equal to 5, got 1e+308"),
    ("negative_speed.yaml", changed((NUMBER, -2.0)), f"{NUMBER}: expected a value greater than or equal to 0.05, got -2.0"),
    ("creeping_speed.yaml", changed((NUMBER, 5e-4)), f"{NUMBER}: expected a value greater than or equal to 0.05, got 0.0005"),
    ("zero_radius.yaml", changed(("hood.radius_m", 0)), "hood.radius_m: expected a value greater than or equal to 0.01, got 0"),
    ("huge_feed_rate.yaml", changed(("feed_conveyor.feed_rate_tph", 1e30)),
     "feed_conveyor.feed_rate_tph: expected a value less than or equal to 20000, got 1e+30"),
    ("bool_for_number.yaml", changed(("hood.radius_m", True)), "hood.radius_m: expected a number, got True"),
    ("text_for_number.yaml", changed(("hood.radius_m", "0.66")), "hood.radius_m: expected a number, got '0.66'"),
    ("list_for_number.yaml", changed(("hood.radius_m", [0.66])), "hood.radius_m: expected a number, got list"),
    ("section_for_number.yaml", changed(("hood.radius_m", {"a": 1})), "hood.radius_m: expected a number, got dict"),
    ("missing_key.yaml", changed(("material.bulk_density_kgm3", DELETE)), "material.bulk_density_kgm3: missing required key"),
    ("unknown_key.yaml", changed(("hood.radius", 0.66)), "hood.radius: unknown key (check the spelling and the unit suffix)"),
    ("duplicate_key.yaml", "name: a\nname: b\n", "not valid YAML at line 2, column 1: duplicate key 'name'"),
    ("not_yaml.yaml", "name: [unclosed\n", "not valid YAML at line 2, column 1: expected ',' or ']', but got '<stream end>'"),
    ("top_level_list.yaml", "- 1\n- 2\n", "expected a mapping of sections at the top level, got list"),
    ("empty_file.yaml", "", "expected a mapping of sections at the top level, got NoneType"),
    ("deep_nesting.yaml", "a: " + "[" * 500 + "]" * 500 + "\n", "not valid YAML at line 1, column 35: nested deeper than 32 levels"),
    ("alias_bomb.yaml", "a: &a [x, x]\nb: &b [*a, *a]\nc: [*b, *b]\n",
     "not valid YAML at line 2, column 8: aliases (*name) are not allowed in input files"),
    ("not_utf8.yaml", b"name: \xff\xfe\n", "cannot be read (UnicodeDecodeError: 'utf-8' codec can't decode byte 0xff in position 6: invalid start byte)"),
    ("entry_at_hood_end.yaml", changed(("chute_flow.hood_entry.theta_deg", 0)),
     "chute_flow.hood_entry.theta_deg: expected an angle on the hood's arc (0..70 deg) at least 0.1 deg before its end (0 deg), got 0"),
    ("entry_outside_hood.yaml", changed(("chute_flow.hood_entry.theta_deg", 85)),
     "chute_flow.hood_entry.theta_deg: expected an angle on the hood's arc (0..70 deg) at least 0.1 deg before its end (0 deg), got 85"),
    ("entry_without_hood.yaml", changed(("hood", DELETE)), "chute_flow.hood_entry: given but the case has no hood"),
    ("receiving_above_spoon_exit.yaml", changed(("receiving_conveyor.surface_z_m", -0.6)),
     "receiving_conveyor.surface_z_m: expected a level below the spoon's exit (z = -1.11 m), got -0.6"),
    ("receiving_above_pulley.yaml", changed(("receiving_conveyor.surface_z_m", 0.5)),
     "receiving_conveyor.surface_z_m: expected a value less than or equal to 0, got 0.5"),
    ("receiving_far_below.yaml", changed(("receiving_conveyor.surface_z_m", -1000)),
     "receiving_conveyor.surface_z_m: expected a value greater than or equal to -10, got -1000"),
    ("z_end_above_pulley.yaml", changed(("trajectory.z_end_m", -0.1)),
     "trajectory.z_end_m: expected a level below the head pulley (below -0.156 m), got -0.1"),
    ("spoon_out_of_reach.yaml", changed(("spoon.centre_m", [3.0, -0.615])), None),
    ("side_walls_above_radius.yaml", changed(("dem", {"side_wall_height_m": 0.7})),
     "dem.side_wall_height_m: expected a height below the hood's radius (0.66 m), got 0.7"),
    ("hood_arc_too_short.yaml", changed(("hood.theta_start_deg", 0.5), ("chute_flow.hood_entry", DELETE)),
     "hood: expected an arc of at least 1 deg from theta_start_deg to theta_end_deg"),
    ("hood_wrong_direction.yaml", changed(("hood.theta_end_deg", 80)),
     "hood: the hood flows towards decreasing θ: theta_start_deg must exceed theta_end_deg"),
    ("liner_key_newline.yaml", changed(("liners", {"polystone\nshell touch PWNED": {"wall_friction": 0.3}, **BASE["liners"]})),
     "liners['polystone\\nshell touch PWNED']: expected a name (a letter, then letters, digits or _, at most 64), got 'polystone\\nshell touch PWNED'"),
    ("liner_ref_hostile.yaml", changed(("hood.liner", "polystone & shell")),
     "hood.liner: expected a name (a letter, then letters, digits or _, at most 64), got 'polystone & shell'"),
    ("unknown_liner.yaml", changed(("hood.liner", "steel")), "hood.liner: unknown liner 'steel' (liners: belt, polystone)"),
    ("name_newline.yaml", changed(("name", "x\nshell touch PWNED")),
     "name: expected one line of printable text (no line breaks, tabs or control characters)"),
    ("name_empty.yaml", changed(("name", "")), "name: expected text of at least 1 characters"),
    ("bulk_above_particle_density.yaml", changed(("material.bulk_density_kgm3", 1000)),
     "material: bulk_density_kgm3 cannot exceed particle_density_kgm3"),
    ("two_sizes.yaml", changed(("material.size_distribution", [{"diameter_m": 0.004, "mass_fraction": 1.0}])),
     "material: give exactly one of particle_diameter_m and size_distribution"),
    ("dump_longer_than_run.yaml", changed(("dem", {"duration_s": 1.0, "dump_interval_s": 2.0})),
     "dem: dump_interval_s must not exceed duration_s"),
    ("seed_too_small.yaml", changed(("dem", {"seed": 5})), "dem.seed: expected a value greater than 10000, got 5"),
    ("unknown_method.yaml", changed(("trajectory", {"methods": ["cema_1997", "newton"]})), None),
    ("repeated_method.yaml", changed(("trajectory", {"methods": ["cema_1997", "cema_1997"]})),
     "trajectory.methods: method 'cema_1997' is listed more than once"),
    ("missing_recording.yaml", changed(("recordings", [{"zone": "hood", "file": "recordings/none.csv"}])), None),
    ("recording_repeated_angle.yaml", changed(("recordings", [{"zone": "hood", "file": "recordings/repeated_angle.csv"}])), None),
    ("recording_outside_arc.yaml", changed(("recordings", [{"zone": "hood", "file": "recordings/outside_arc.csv"}])), None),
    ("recording_all_empty.yaml", changed(("recordings", [{"zone": "hood", "file": "recordings/all_empty.csv"}])), None),
    ("recording_bad_cell.yaml", changed(("recordings", [{"zone": "hood", "file": "recordings/bad_cell.csv"}])), None),
]

HEADER = "theta_deg,v_avg_mps,v_min_mps,v_max_mps,n\n"
RECORDINGS = {
    "table2_5tph.csv": (HERE.parents[2] / "cases" / "recordings" / "uow_hood_2mps_5tph.csv").read_text(),
    "repeated_angle.csv": HEADER + "45,2.2,1.66,2.66,14\n40,2.25,1.78,2.72,20\n45,2.2,1.66,2.66,14\n",
    "outside_arc.csv": HEADER + "45,2.2,1.66,2.66,14\n75,2.25,1.78,2.72,20\n",
    "all_empty.csv": HEADER + "45,2.2,1.66,2.66,0\n40,2.25,1.78,2.72,0\n",
    "bad_cell.csv": HEADER + "45,fast,1.66,2.66,14\n",
}
#: Messages of the recordings classes (their file is the recordings file, not the case).
RECORDING_MESSAGES = {
    "unknown_method.yaml": "trajectory.methods[1]: expected one of 'cema_1997', 'cema_6', 'mhea', 'goodyear', 'booth', "
                           "'dunlop', 'golka', 'golka_divergent', 'korzen' or 'korzen_drag', got 'newton'",
    "spoon_out_of_reach.yaml": "spoon: the stream never meets the spoon's circle: the stream cannot reach the spoon; move it: s"
                               'poon.centre_m: [0.87, -0.615] would meet it at θ = 23.1 deg, 23.1 deg to its surface; or give chute_flow.spoon_entry, or let chute design place it',
    "missing_recording.yaml": "recordings[0].file: file not found: {here}/recordings/none.csv",
    "recording_repeated_angle.yaml": "{here}/recordings/repeated_angle.csv: line 4, column theta_deg: angle 45 deg is "
                                     "given again (first on line 2): give each bin once",
    "recording_outside_arc.yaml": "{here}/recordings/outside_arc.csv: line 3, column theta_deg: expected an angle on "
                                  "the hood's arc (0..70 deg), got 75",
    "recording_all_empty.yaml": "{here}/recordings/all_empty.csv: every bin has n = 0: the file holds no measurement",
    "recording_bad_cell.yaml": "{here}/recordings/bad_cell.csv: line 2, column v_avg_mps: expected a number, got 'fast'",
}


def main() -> None:
    (HERE / "recordings").mkdir(exist_ok=True)
    for name, text in RECORDINGS.items():
        (HERE / "recordings" / name).write_text(text)
    rows = []
    for name, text, message in CLASSES:
        path = HERE / name
        path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
        rows.append(f"{name}\t{message if message is not None else RECORDING_MESSAGES[name]}")
    (HERE / "expected.tsv").write_text("# file<TAB>message after 'Error: ' ({here} is this folder; "
                                       "a message without a file of its own follows '<case file>: ')\n"
                                       + "\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
