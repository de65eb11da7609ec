"""Numeric tables behind :mod:`models.occupant`, transcribed once so the product runs without them.

Every table below is a copy of a value set in the project's shared reference files; the comment above
each one names the file and the JSON key it came from.  ``tests/test_occupant.py`` cross-checks every
number here against those files when they are present (see :func:`reference_dir`).

Source thesis: P. Mondal, PhD thesis, University of East London, 2020 ("the thesis"); its text is in
``shared/reference/thesis_chapters_3-5_and_appendices.txt`` and its numbers in
``shared/reference/thesis_data.json``.  Peer data (de Leva 1996, Plagenhoef 1983, ANSUR II) are in
``shared/reference/peer_data.json``.  Units: as in the key names (percent, cm, m, kg, kg/m^3).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

# --------------------------------------------------------------------------------------------------
# Segment mass, percent of body mass.
# thesis_data.json -> occupant.segment_mass_percent_plagenhoef_1983_table9   (thesis Table 9, left)
PLAGENHOEF_1983_PCT = {
    "male": {"head": 8.26, "trunk": 55.1, "thorax": 20.1, "abdomen": 13.06, "pelvis": 13.66,
             "upper_arm": 3.25, "forearm": 1.87, "hand": 0.65, "thigh": 10.5, "leg": 4.75,
             "foot": 1.43},
    "female": {"head": 8.2, "trunk": 53.2, "thorax": 17.02, "abdomen": 12.24, "pelvis": 15.96,
               "upper_arm": 2.9, "forearm": 1.57, "hand": 0.5, "thigh": 11.75, "leg": 5.35,
               "foot": 1.33},
}
# thesis_data.json -> occupant.segment_mass_percent_de_leva_1996_table9     (thesis Table 9, right)
DE_LEVA_1996_PCT = {
    "male": {"head_neck": 6.94, "trunk": 43.46, "upper_arm": 2.71, "forearm": 1.62, "hand": 0.61,
             "thigh": 14.16, "shank": 4.33, "foot": 1.37},
    "female": {"head_neck": 6.68, "trunk": 42.58, "upper_arm": 2.55, "forearm": 1.38, "hand": 0.56,
               "thigh": 14.78, "shank": 4.81, "foot": 1.29},
}
# peer_data.json -> anthropometry.plagenhoef_1983.alt_split_pct  (Plagenhoef's head-neck / trunk split;
# kept for comparison only: the thesis' torso is thorax + abdomen + pelvis, see models/occupant.py)
PLAGENHOEF_1983_ALT_SPLIT_PCT = {
    "male": {"head_neck": 8.96, "trunk": 46.84},
    "female": {"head_neck": 8.2, "trunk": 45.0},
}

# --------------------------------------------------------------------------------------------------
# thesis_data.json -> occupant.total_mass_kg   (thesis Section 3.1: the 50th percentile male, 77.3 kg)
THESIS_BODY_MASS_KG = 77.3

# thesis_data.json -> occupant.anthropometric_dimensions_table11_cm   (thesis Table 11, cm).
# The thesis' Table 11 lists "Upper leg length" twice (60.50 and 61.54) and "Lower leg length" twice
# (45.00 and 50.39); Table 12 uses 60.50 and 45.00, which are the values kept here (as in the JSON).
TABLE11_CM = {
    "standing_height": 175.49, "shoulder_height_seated": 59.8, "head_length_incl_neck": 31.31,
    "head_breadth_incl_neck": 15.5, "shoulder_to_elbow_length": 36.88, "forearm_hand_length": 26.92,
    "biceps_circumference": 24.4, "elbow_circumference": 27.3, "forearm_circumference": 22.8,
    "wrist_circumference": 15.6, "thigh_circumference": 46.7, "upper_leg_circumference": 42.4,
    "knee_circumference": 35.1, "calf_circumference": 31.9, "ankle_circumference": 23.9,
    "ankle_height_outside": 6.1, "foot_breadth": 10.0, "foot_length": 26.5,
    "upper_leg_length": 60.5, "thigh_thickness": 15.5, "lower_leg_length": 45.0,
    "ground_to_shoulder": 144.18, "chest_depth": 24.5, "abdominal_depth": 27.5,
    "average_torso_depth": 26.0, "torso_height": 59.8, "torso_top_width": 48.5,
    "torso_bottom_width": 39.0, "average_torso_width": 43.75, "hand_length_fist": 6.94,
    "hand_width": 9.03, "hand_depth": 2.41,
}

# thesis_data.json -> occupant.ellipsoids_table12   (thesis Table 12): semi-axes (a, b = depth, c = long
# axis) in metres, mass in kg, per ellipsoid; 'count' ellipsoids of each kind in the body (14 in all).
TABLE12 = {
    "head_neck": {"a": 0.0775, "b": 0.0775, "c": 0.1566, "mass": 5.36, "count": 1},
    "torso":     {"a": 0.2188, "b": 0.13,   "c": 0.299,  "mass": 36.19, "count": 1},
    "upper_arm": {"a": 0.0388, "b": 0.0388, "c": 0.1844, "mass": 2.51, "count": 2},
    "lower_arm": {"a": 0.0363, "b": 0.0363, "c": 0.1346, "mass": 1.45, "count": 2},
    "hand":      {"a": 0.0452, "b": 0.0121, "c": 0.0347, "mass": 0.5,  "count": 2},
    "upper_leg": {"a": 0.0675, "b": 0.0775, "c": 0.3025, "mass": 8.12, "count": 2},
    "lower_leg": {"a": 0.0508, "b": 0.0508, "c": 0.225,  "mass": 3.67, "count": 2},
    "foot":      {"a": 0.05,   "b": 0.0305, "c": 0.1325, "mass": 1.06, "count": 2},
}

# thesis_data.json -> occupant.densities_table13_kg_m3   (thesis Table 13; the same values, in
# tonne/mm^3, are the *Density cards of the thesis' ABAQUS input, Appendix B)
TABLE13_DENSITY_KG_M3 = {
    "head_neck": 1362.31, "torso": 1016.35, "upper_arm": 2156.31, "lower_arm": 1946.68,
    "hand": 6354.95, "upper_leg": 1224.81, "lower_leg": 1511.12, "foot": 1251.43,
}

# thesis_data.json -> occupant.posture_joint_coordinates_table4_m   (thesis Table 4, m), in the THESIS
# frame: X fore-aft (negative = forward), Y vertical (up), Z lateral (left positive); origin = body
# mid-plane at the seat pivot axis.  models/occupant.py converts to the ISO 2631 frame.
TABLE4_JOINTS_THESIS_FRAME_M = {
    "hip_left": (-0.1335, 0.10662, 0.13164), "hip_right": (-0.1335, 0.10662, -0.13164),
    "waist": (-0.1235, 0.1085, 0.0),
    "knee_left": (-0.47798, 0.13186, 0.07028), "knee_right": (-0.47798, 0.13186, -0.07028),
    "ankle_left": (-0.81072, -0.18257, 0.0308), "ankle_right": (-0.81072, -0.18257, -0.0308),
    "neck": (0.02851, 0.67929, 0.0), "head": (0.07127, 0.82857, 0.0),
    "shoulder_left": (0.00381, 0.58688, 0.21694), "shoulder_right": (0.00381, 0.58688, -0.21694),
    "elbow_left": (-0.16579, 0.33363, 0.21653), "elbow_right": (-0.16579, 0.33363, -0.21653),
    "wrist_left": (-0.37845, 0.49251, 0.19236), "wrist_right": (-0.37845, 0.49251, -0.19236),
}

# thesis_data.json -> occupant.posture_other   (thesis Section 3.4.1)
STEERING_WHEEL_DIAMETER_IN = 15.0          # 'AX size: 15 in diameter x 3.5 in grip'
STEERING_WHEEL_RADIUS_M = STEERING_WHEEL_DIAMETER_IN * 0.0254 / 2.0   # 0.1905 m, rim centre line
GAP_BETWEEN_FEET_M = 0.0762                # gap_between_feet_m (3 in)

# peer_data.json -> anthropometry.percentiles_ansur_ii   (ANSUR II 2012, unweighted percentiles)
# stature and sitting height converted from mm to m.
ANSUR_II = {
    "female": {"P5": {"stature_m": 1.525, "mass_kg": 51.3, "sitting_height_m": 0.803},
               "P50": {"stature_m": 1.626, "mass_kg": 66.8, "sitting_height_m": 0.857},
               "P95": {"stature_m": 1.740, "mass_kg": 87.1, "sitting_height_m": 0.912}},
    "male": {"P5": {"stature_m": 1.648, "mass_kg": 64.4, "sitting_height_m": 0.860},
             "P50": {"stature_m": 1.755, "mass_kg": 84.6, "sitting_height_m": 0.918},
             "P95": {"stature_m": 1.870, "mass_kg": 110.7, "sitting_height_m": 0.977}},
}


# --------------------------------------------------------------------------------------------------
def reference_dir() -> Path | None:
    """The shared reference folder, or None when it is absent (the product never needs it).

    ``$SEAT_FMU_REFERENCE_DIR`` if set, else ``<repo root>/../shared/reference``.
    """
    env = os.environ.get("SEAT_FMU_REFERENCE_DIR")
    path = Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "reference"
    return path if path.is_dir() else None


def load_reference(filename: str) -> dict | None:
    """Parsed JSON file from :func:`reference_dir` (e.g. 'thesis_data.json'), or None if unavailable."""
    folder = reference_dir()
    if folder is None or not (folder / filename).is_file():
        return None
    with open(folder / filename, encoding="utf-8") as fh:
        return json.load(fh)
