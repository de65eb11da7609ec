"""Seated-driver occupant: 14 ellipsoidal segments in the thesis' driving posture.

Source: P. Mondal, PhD thesis (UEL 2020), Sections 3.1-3.4: segment masses (Tables 9, 10, 12),
anthropometric dimensions (Table 11), ellipsoids (Table 12), densities (Table 13) and the seated
joint coordinates (Table 4).  The text is ``shared/reference/thesis_chapters_3-5_and_appendices.txt``,
the numbers ``shared/reference/thesis_data.json`` key ``occupant``; the peer data (de Leva 1996,
Plagenhoef 1983, ANSUR II percentiles) ``shared/reference/peer_data.json`` key ``anthropometry``.
The values used at run time are copied in :mod:`models.anthropometry_data` (with their keys), so the
shared folder is not needed by the product; ``tests/test_occupant.py`` checks the copy.

The thesis body has 14 ellipsoids (Table 12 quantities 1+1+6x2; Appendix B has 14 body parts), not 15.

Method (details and checks in docs/occupant.md)
------------------------------------------------
1. Masses.  Table 12 takes each segment from one of Table 9's two sources, male column, x 77.3 kg:
   upper arm, forearm, hand, thigh, leg from Plagenhoef 1983; head+neck and foot from de Leva 1996;
   torso = Plagenhoef thorax + abdomen + pelvis = 20.10 + 13.06 + 13.66 = 46.82 %, which gives the
   printed 36.19 kg exactly (and the unrounded 36.192 kg behind Table 13).  Plagenhoef's trunk
   without head, 55.10 - 8.26 = 46.84 % (peer_data alt_split), would give 36.21 kg.
   The same mapping with the female columns is used for women (torso 17.02+12.24+15.96 = 45.22 %).
   The ellipsoids carry 98.54 % (male) / 98.62 % (female) of the body mass: the thesis drops 1.13 kg
   of its 77.3 kg (Table 12 sums to 76.17 kg).  Segment masses are kept as the method gives them;
   the difference is reported by :attr:`Occupant.unmodelled_mass`, not redistributed.
2. Semi-axes from Table 11 (:func:`thesis_ellipsoids`): see the function's docstring.
3. Preset 'M50' is the thesis' occupant: Table 12 masses and semi-axes as printed, Table 13 densities
   as printed (the values of the thesis' ABAQUS *Density cards).  Table 13 was computed from the
   unrounded masses and semi-axes with pi = 3.141, so for M50 ``density * volume`` differs from the
   Table 12 mass by up to 1.03 % (hand).  This is the only occupant for which density != mass/volume.
   Other occupants (:func:`scaled_ellipsoids`): sex-specific fractions x body mass; long axes c scaled
   from M50 by the sitting-height ratio (head_neck, torso) or the stature ratio (limbs, hands, feet);
   volume = mass / Table-13 density; cross-section (a, b) keeps the Table 12 a/b ratio.  This is the
   brief's "a, b scaled by sqrt((m/m_M50)/(c/c_M50))" with the M50 girths taken at Table 13 density.
   Reference M50: stature 1.7549 m (Table 11), sitting height 0.918 m (ANSUR II male P50, whose
   stature 1.755 m matches; the thesis gives none).
4. Posture: thesis Table 4 (the Chapter 2 driver), converted to the ISO frame, used as given for M50
   and scaled by the stature ratio about the origin otherwise, with two vehicle-fixed exceptions:
   the wrists keep Table 4's lateral position |y| = 0.19236 m on the 15-in wheel rim (radius
   0.1905 m) for every occupant, and the ankles are placed laterally so that the feet have the
   thesis' 3-in (0.0762 m) gap between their inner edges (Table 4's ankles are only 0.0616 m apart,
   which would make the 0.10 m wide feet overlap by 0.038 m).  Hands: fist continuing the forearm
   from the wrist, palm facing the wheel centre; wheel centre at the wrists' mean x, z on the
   mid-plane, wheel axis along the forearms.  Feet: 100 deg ankle angle (assumption), sole on the pedal.

Frame: ISO 2631 / vehicle basicentric, x forward, y left, z up, metres, origin = Table 4's origin
(body mid-plane at the seat pivot axis).  Table 4 is (X aft-positive, Y up, Z left); x = -X, y = Z,
z = Y.  The thesis frame is right-handed (X x Y = aft x up = left = Z) and the map has determinant
+1, so it is a proper rotation and the ISO frame is right-handed too.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from . import anthropometry_data as data

__all__ = [
    "AnthropometryError", "Segment", "Occupant", "PRESETS", "SEGMENT_NAMES", "SEGMENT_KINDS",
    "JOINT_NAMES", "occupant_from_preset", "custom_occupant", "mass_fractions", "thesis_ellipsoids",
    "scaled_ellipsoids", "modelled_mass_fraction", "table4_joints_iso", "MASS_FRACTION_SOURCE",
]


class AnthropometryError(ValueError):
    """Invalid occupant input; the message starts with the offending field, e.g. 'occupant.mass_kg: '."""


SEGMENT_KINDS = ("head_neck", "torso", "upper_arm", "lower_arm", "hand", "upper_leg", "lower_leg",
                 "foot")
SEGMENT_NAMES = ("head_neck", "torso",
                 "upper_arm_left", "upper_arm_right", "lower_arm_left", "lower_arm_right",
                 "hand_left", "hand_right", "upper_leg_left", "upper_leg_right",
                 "lower_leg_left", "lower_leg_right", "foot_left", "foot_right")
JOINT_NAMES = ("hip_left", "hip_right", "waist", "knee_left", "knee_right", "ankle_left",
               "ankle_right", "neck", "head", "shoulder_left", "shoulder_right", "elbow_left",
               "elbow_right", "wrist_left", "wrist_right")
# joint at the c- end and at the c+ end of each kind (side suffix added for paired segments).
# hand: c- end at the wrist.  foot: no joint on its axis; 'ankle' is the joint it hangs from (the
# ankle lies above the rear of the foot, see _foot_frame), so proximal = ankle, distal = ''.
_KIND_JOINTS = {"head_neck": ("neck", "head"), "torso": ("waist", "neck"),
                "upper_arm": ("shoulder", "elbow"), "lower_arm": ("elbow", "wrist"),
                "hand": ("wrist", ""), "upper_leg": ("hip", "knee"), "lower_leg": ("knee", "ankle"),
                "foot": ("ankle", "")}
# long axis c scales with sitting height for these kinds, with stature for all others
_SITTING_HEIGHT_KINDS = ("head_neck", "torso")

# which Table 9 entry gives each kind's mass (male/female column of the same source)
MASS_FRACTION_SOURCE = {
    "head_neck": "de Leva 1996 head & neck",
    "torso": "Plagenhoef 1983 thorax + abdomen + pelvis",
    "upper_arm": "Plagenhoef 1983 upper arm",
    "lower_arm": "Plagenhoef 1983 forearm",
    "hand": "Plagenhoef 1983 hand",
    "upper_leg": "Plagenhoef 1983 thigh",
    "lower_leg": "Plagenhoef 1983 leg",
    "foot": "de Leva 1996 foot",
}

M50_STATURE_M = data.TABLE11_CM["standing_height"] / 100.0          # 1.7549 m
M50_SITTING_HEIGHT_M = data.ANSUR_II["male"]["P50"]["sitting_height_m"]  # 0.918 m (ANSUR II)
ANKLE_ANGLE_DEG = 100.0      # shank-foot angle, sagittal plane (assumption: typical driving posture)
FOOT_CENTRE_FORWARD = 0.6    # foot centre lies 0.6 c_foot ahead of the ankle along the foot axis
NEAR_HORIZONTAL_SIN = 0.5    # segments within 30 deg of horizontal take an upward depth axis b

# limits of custom occupants
MASS_RANGE_KG = (30.0, 200.0)
STATURE_RANGE_M = (1.30, 2.20)
SITTING_RATIO_RANGE = (0.40, 0.60)
BMI_RANGE = (13.0, 60.0)

# name -> (sex, ANSUR II percentile) ; 'M50' is the thesis' occupant, not ANSUR's P50 male.
_PRESET_SOURCES = {"F05": ("female", "P5"), "M95": ("male", "P95"), "F50": ("female", "P50"),
                   "M05": ("male", "P5")}
PRESETS = ("M50", "F05", "M95", "F50", "M05")


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Segment:
    """One ellipsoid of the occupant.

    semi_axes = (a, b, c) in m, c the long axis, b the depth (Table 12's convention).
    axes: columns are the unit vectors of the local a, b, c axes in the global frame, (a, b, c)
    right-handed (a = b x c, det +1).  density in kg/m^3 equals mass / (4/3 pi a b c), except for
    preset 'M50', which carries the printed Table 13 densities (see the module docstring).
    proximal / distal: joint at the c- / c+ end ('' if none; the foot's proximal is its ankle).
    """
    name: str
    kind: str
    side: str
    mass: float
    semi_axes: tuple[float, float, float]
    density: float
    centre: np.ndarray
    axes: np.ndarray
    proximal: str
    distal: str

    @property
    def volume(self) -> float:
        a, b, c = self.semi_axes
        return 4.0 / 3.0 * math.pi * a * b * c

    def end(self, sign: int) -> np.ndarray:
        """Tip of the long axis: sign=-1 the c- (proximal) end, +1 the c+ (distal) end."""
        return self.centre + float(np.sign(sign)) * self.semi_axes[2] * self.axes[:, 2]


@dataclass(frozen=True, eq=False)
class Occupant:
    """A seated driver: body data, the 14 segments (order of SEGMENT_NAMES), joints and landmarks.

    All coordinates in the ISO 2631 frame (x forward, y left, z up, m, origin at the seat pivot axis
    in the body mid-plane).  landmarks: 'seat_reference' (origin), 'h_point' (mid-hip),
    'wheel_centre', 'pedal_left'/'pedal_right' (centre of each sole, on the pedal), 'grip_left'/
    'grip_right' (point of the rim centre-line nearest each hand centre).  wheel_axis: unit normal
    of the rim plane, pointing forward (away from the driver).
    """
    name: str
    sex: str
    mass: float
    stature: float
    sitting_height: float
    segments: tuple[Segment, ...]
    joints: dict[str, np.ndarray]
    landmarks: dict[str, np.ndarray]
    wheel_radius: float = data.STEERING_WHEEL_RADIUS_M
    wheel_axis: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    method: str = ""

    def segment(self, name: str) -> Segment:
        for seg in self.segments:
            if seg.name == name:
                return seg
        raise AnthropometryError(f"occupant.segment: unknown segment {name!r}; "
                                 f"valid: {', '.join(s.name for s in self.segments)}")

    @property
    def total_segment_mass(self) -> float:
        return float(sum(s.mass for s in self.segments))

    @property
    def unmodelled_mass(self) -> float:
        """Body mass not carried by any ellipsoid (the thesis' segment set omits ~1.5 %)."""
        return self.mass - self.total_segment_mass

    def summary_table(self) -> str:
        lines = [f"Occupant {self.name}: {self.sex}, {self.mass:.2f} kg, stature {self.stature:.4f} m, "
                 f"sitting height {self.sitting_height:.4f} m  [{self.method}]",
                 f"{'segment':<16}{'mass kg':>9}{'a m':>9}{'b m':>9}{'c m':>9}{'density kg/m3':>15}"]
        for s in self.segments:
            a, b, c = s.semi_axes
            lines.append(f"{s.name:<16}{s.mass:>9.3f}{a:>9.4f}{b:>9.4f}{c:>9.4f}{s.density:>15.2f}")
        lines.append(f"{'total':<16}{self.total_segment_mass:>9.3f}   (body {self.mass:.2f} kg, "
                     f"not in ellipsoids {self.unmodelled_mass:.3f} kg)")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        """Plain JSON-able description (e.g. a build-cache key)."""
        return {
            "name": self.name, "sex": self.sex, "mass": self.mass, "stature": self.stature,
            "sitting_height": self.sitting_height, "wheel_radius": self.wheel_radius,
            "wheel_axis": self.wheel_axis.tolist(), "method": self.method,
            "segments": [{"name": s.name, "kind": s.kind, "side": s.side, "mass": s.mass,
                          "semi_axes": list(s.semi_axes), "density": s.density,
                          "centre": s.centre.tolist(), "axes": s.axes.tolist(),
                          "proximal": s.proximal, "distal": s.distal} for s in self.segments],
            "joints": {k: v.tolist() for k, v in self.joints.items()},
            "landmarks": {k: v.tolist() for k, v in self.landmarks.items()},
        }


# ------------------------------------------------------------------------------------------------
# masses and ellipsoids
def mass_fractions(sex: str) -> dict[str, float]:
    """Mass fraction of ONE ellipsoid of each kind (0..1), per MASS_FRACTION_SOURCE.

    Percentages from thesis Table 9 (thesis_data.json occupant.segment_mass_percent_*_table9).
    """
    sex = _check_sex(sex)
    p, d = data.PLAGENHOEF_1983_PCT[sex], data.DE_LEVA_1996_PCT[sex]
    pct = {"head_neck": d["head_neck"], "torso": p["thorax"] + p["abdomen"] + p["pelvis"],
           "upper_arm": p["upper_arm"], "lower_arm": p["forearm"], "hand": p["hand"],
           "upper_leg": p["thigh"], "lower_leg": p["leg"], "foot": d["foot"]}
    return {k: v / 100.0 for k, v in pct.items()}


def modelled_mass_fraction(sex: str) -> float:
    """Sum of the fractions over all 14 ellipsoids (0.9854 male, 0.9862 female)."""
    f = mass_fractions(sex)
    return sum(f[k] * data.TABLE12[k]["count"] for k in SEGMENT_KINDS)


def thesis_ellipsoids(dims_cm: dict | None = None, body_mass: float = data.THESIS_BODY_MASS_KG,
                      sex: str = "male", pi: float = math.pi) -> dict[str, dict[str, float]]:
    """The thesis' construction of Table 12 from Table 11 (semi-axes in m, masses in kg, unrounded).

    head_neck: a = b = head breadth/2, c = head length incl. neck/2
    torso:     a = average torso width/2, b = average torso depth/2, c = torso height/2
    upper_arm: a = b = biceps circumference/(2 pi), c = shoulder-elbow length/2
    lower_arm: a = b = forearm circumference/(2 pi), c = 'forearm hand length'/2 (26.92 cm: despite
               its label this is a forearm length - de Leva's elbow-wrist is 26.89 cm - and it matches
               Table 4's elbow-wrist distance 0.267 m)
    hand:      a = hand width/2, b = hand depth/2, c = fist length/2
    upper_leg: a = upper leg circumference/(2 pi), b = thigh thickness/2, c = upper leg length/2 (60.5)
    lower_leg: a = b = calf circumference/(2 pi), c = lower leg length/2 (45.0)
    foot:      a = foot breadth/2, b = ankle height/2, c = foot length/2
    Each dict also has 'density' = mass / (4/3 pi a b c) with the given ``pi``: pi = 3.141 reproduces
    the thesis' Table 13 volumes and densities (to 1e-6).
    """
    t = data.TABLE11_CM if dims_cm is None else dims_cm
    f = mass_fractions(sex)
    half = {  # (a, b, c) in cm
        "head_neck": (t["head_breadth_incl_neck"] / 2, t["head_breadth_incl_neck"] / 2,
                      t["head_length_incl_neck"] / 2),
        "torso": (t["average_torso_width"] / 2, t["average_torso_depth"] / 2, t["torso_height"] / 2),
        "upper_arm": (t["biceps_circumference"] / (2 * pi), t["biceps_circumference"] / (2 * pi),
                      t["shoulder_to_elbow_length"] / 2),
        "lower_arm": (t["forearm_circumference"] / (2 * pi), t["forearm_circumference"] / (2 * pi),
                      t["forearm_hand_length"] / 2),
        "hand": (t["hand_width"] / 2, t["hand_depth"] / 2, t["hand_length_fist"] / 2),
        "upper_leg": (t["upper_leg_circumference"] / (2 * pi), t["thigh_thickness"] / 2,
                      t["upper_leg_length"] / 2),
        "lower_leg": (t["calf_circumference"] / (2 * pi), t["calf_circumference"] / (2 * pi),
                      t["lower_leg_length"] / 2),
        "foot": (t["foot_breadth"] / 2, t["ankle_height_outside"] / 2, t["foot_length"] / 2),
    }
    out = {}
    for kind in SEGMENT_KINDS:
        a, b, c = (v / 100.0 for v in half[kind])
        m = f[kind] * body_mass
        out[kind] = {"a": a, "b": b, "c": c, "mass": m, "density": m / (4.0 / 3.0 * pi * a * b * c)}
    return out


def scaled_ellipsoids(sex: str, mass: float, stature: float,
                      sitting_height: float) -> dict[str, dict[str, float]]:
    """Ellipsoids of a non-thesis occupant, scaled from the thesis M50 (Table 12 / Table 13).

    mass  = fraction(sex) x body mass
    c     = c_M50 x (sitting_height / 0.918) for head_neck, torso; x (stature / 1.7549) otherwise
    a, b  : volume = mass / rho_Table13, so every segment keeps the thesis density; a/b as Table 12.
    """
    f = mass_fractions(sex)
    r_sit = sitting_height / M50_SITTING_HEIGHT_M
    r_sta = stature / M50_STATURE_M
    out = {}
    for kind in SEGMENT_KINDS:
        ref = data.TABLE12[kind]
        rho = data.TABLE13_DENSITY_KG_M3[kind]
        m = f[kind] * mass
        c = ref["c"] * (r_sit if kind in _SITTING_HEIGHT_KINDS else r_sta)
        ab = m / rho / (4.0 / 3.0 * math.pi * c)
        q = ref["a"] / ref["b"]
        b = math.sqrt(ab / q)
        out[kind] = {"a": q * b, "b": b, "c": c, "mass": m, "density": rho}
    return out


def _m50_ellipsoids() -> dict[str, dict[str, float]]:
    """Thesis Table 12 as printed, with the Table 13 densities as printed."""
    return {k: {"a": v["a"], "b": v["b"], "c": v["c"], "mass": v["mass"],
                "density": data.TABLE13_DENSITY_KG_M3[k]} for k, v in data.TABLE12.items()}


# ------------------------------------------------------------------------------------------------
# posture
_THESIS_TO_ISO = np.array([[-1.0, 0.0, 0.0],    # x_iso = -X   (X positive aft)
                           [0.0, 0.0, 1.0],     # y_iso =  Z   (Z positive left)
                           [0.0, 1.0, 0.0]])    # z_iso =  Y   (Y positive up)
# det(_THESIS_TO_ISO) = +1: both frames right-handed (X x Y = aft x up = left = Z).


def table4_joints_iso() -> dict[str, np.ndarray]:
    """Thesis Table 4 joint coordinates in the ISO frame (m), unscaled, unmodified."""
    return {k: _THESIS_TO_ISO @ np.asarray(v, dtype=float)
            for k, v in data.TABLE4_JOINTS_THESIS_FRAME_M.items()}


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise AnthropometryError("occupant.posture: two joints coincide")
    return v / n


def _limb_frame(c_vec: np.ndarray) -> np.ndarray:
    """(a, b, c) columns for a segment whose long axis runs along c_vec (proximal -> distal).

    b is perpendicular to c and to the global y axis (so it lies in the x-z plane, i.e. the sagittal
    plane): b = +-(y x c)/|y x c|.  Sign: the forward-pointing one (b_x > 0), except for segments
    within 30 deg of horizontal (|c_z| < 0.5, the thighs), which take the upward one (b_z > 0: the
    seated thigh's thickness is vertical).  a = b x c, so (a, b, c) is right-handed and a is close to
    lateral: a points right (-y) when b = +(y x c)/|y x c| (torso, head_neck, lower arms in Table 4's
    posture) and left (+y) otherwise (upper arms, thighs, shanks).
    """
    c = _unit(np.asarray(c_vec, dtype=float))
    b = _unit(np.array([c[2], 0.0, -c[0]]))          # y x c
    if abs(c[2]) < NEAR_HORIZONTAL_SIN:
        if b[2] < 0:
            b = -b
    elif b[0] < 0:
        b = -b
    return np.column_stack([np.cross(b, c), b, c])


def _hand_frame(forearm_dir: np.ndarray, side_sign: float) -> np.ndarray:
    """Hand gripping the rim at 9 / 3 o'clock.

    c along the forearm (the fist continues the forearm, wrist straight); b (the thin axis, hand depth)
    normal to the palm, the palm facing the wheel centre: b = the inboard lateral direction (-y for the
    left hand, +y for the right) made perpendicular to c; a = b x c (hand width) then runs along the rim
    tangent: backward-up for the left hand, forward-down for the right.
    """
    c = _unit(forearm_dir)
    inboard = np.array([0.0, -side_sign, 0.0])
    b = _unit(inboard - (inboard @ c) * c)
    return np.column_stack([np.cross(b, c), b, c])


def _foot_frame(knee: np.ndarray, ankle: np.ndarray) -> np.ndarray:
    """Foot in the sagittal plane at ANKLE_ANGLE_DEG (100 deg) to the shank.

    c = heel -> toe, at 100 deg from the ankle -> knee direction (both projected on the x-z plane),
    rotated toward forward / down; b = normal to the sole pointing away from it (dorsal, up-back);
    a = b x c = +y (left) for both feet.  The foot centre is placed FOOT_CENTRE_FORWARD * c_foot
    ahead of the ankle along c and b_foot below it (global -z); the sole centre (centre - b_foot * b)
    is the pedal contact point.  The ankle then lies inside the foot ellipsoid, near its upper surface.
    With Table 4's shank (43.4 deg below horizontal) the foot is 36.6 deg toe-up, so the sole centre is
    only ~8 mm below the ankle in z (2 b_foot below it along the foot normal).
    """
    up_shank = ankle - knee
    up_shank = -np.array([up_shank[0], 0.0, up_shank[2]])      # ankle -> knee, sagittal projection
    theta = math.atan2(up_shank[2], up_shank[0]) - math.radians(ANKLE_ANGLE_DEG)
    c = np.array([math.cos(theta), 0.0, math.sin(theta)])
    b = np.array([-math.sin(theta), 0.0, math.cos(theta)])
    return np.column_stack([np.cross(b, c), b, c])


def _frozen(v) -> np.ndarray:
    arr = np.array(v, dtype=float)
    arr.setflags(write=False)
    return arr


def _assemble(name: str, sex: str, mass: float, stature: float, sitting_height: float,
              ell: dict[str, dict[str, float]], method: str) -> Occupant:
    """Place the ellipsoids in the (scaled) Table 4 posture."""
    ratio = stature / M50_STATURE_M
    t4 = table4_joints_iso()
    joints = {k: v * ratio for k, v in t4.items()}
    # vehicle-fixed lateral positions: wrists on the rim, feet 3 in apart (module docstring, item 4)
    y_wrist = abs(t4["wrist_left"][1])
    y_ankle = data.GAP_BETWEEN_FEET_M / 2.0 + ell["foot"]["a"]
    for side, sgn in (("left", 1.0), ("right", -1.0)):
        joints[f"wrist_{side}"][1] = sgn * y_wrist
        joints[f"ankle_{side}"][1] = sgn * y_ankle

    segs: dict[str, Segment] = {}
    landmarks: dict[str, np.ndarray] = {}
    forearm = {}

    def add(seg_name, kind, side, centre, axes):
        e = ell[kind]
        sfx = "" if side == "centre" else "_" + side
        prox, dist = _KIND_JOINTS[kind]
        segs[seg_name] = Segment(
            name=seg_name, kind=kind, side=side, mass=float(e["mass"]),
            semi_axes=(float(e["a"]), float(e["b"]), float(e["c"])), density=float(e["density"]),
            centre=_frozen(centre), axes=_frozen(axes),
            proximal=prox + sfx if prox else "", distal=dist + sfx if dist else "")

    def add_between(seg_name, kind, side):
        sfx = "" if side == "centre" else "_" + side
        p, q = (joints[j + sfx] for j in _KIND_JOINTS[kind])
        add(seg_name, kind, side, 0.5 * (p + q), _limb_frame(q - p))

    add_between("head_neck", "head_neck", "centre")
    add_between("torso", "torso", "centre")
    for side in ("left", "right"):
        add_between(f"upper_arm_{side}", "upper_arm", side)
        add_between(f"lower_arm_{side}", "lower_arm", side)
        forearm[side] = _unit(joints[f"wrist_{side}"] - joints[f"elbow_{side}"])
    for side, sgn in (("left", 1.0), ("right", -1.0)):
        axes = _hand_frame(forearm[side], sgn)
        centre = joints[f"wrist_{side}"] + ell["hand"]["c"] * axes[:, 2]
        add(f"hand_{side}", "hand", side, centre, axes)
    for side in ("left", "right"):
        add_between(f"upper_leg_{side}", "upper_leg", side)
        add_between(f"lower_leg_{side}", "lower_leg", side)
    for side in ("left", "right"):
        ankle = joints[f"ankle_{side}"]
        axes = _foot_frame(joints[f"knee_{side}"], ankle)
        cf, bf = ell["foot"]["c"], ell["foot"]["b"]
        centre = ankle + FOOT_CENTRE_FORWARD * cf * axes[:, 2] - np.array([0.0, 0.0, bf])
        add(f"foot_{side}", "foot", side, centre, axes)
        landmarks[f"pedal_{side}"] = centre - bf * axes[:, 1]          # sole centre, on the pedal

    # steering wheel: centre at the wrists' mean x, z on the mid-plane; axis along the forearms
    wl, wr = joints["wrist_left"], joints["wrist_right"]
    wheel_centre = np.array([(wl[0] + wr[0]) / 2, 0.0, (wl[2] + wr[2]) / 2])
    mean_fa = forearm["left"] + forearm["right"]
    wheel_axis = _unit(np.array([mean_fa[0], 0.0, mean_fa[2]]))
    R = data.STEERING_WHEEL_RADIUS_M
    for side in ("left", "right"):
        d = segs[f"hand_{side}"].centre - wheel_centre
        d_plane = d - (d @ wheel_axis) * wheel_axis
        landmarks[f"grip_{side}"] = wheel_centre + R * _unit(d_plane)
    landmarks.update({
        "seat_reference": np.zeros(3),
        "h_point": 0.5 * (joints["hip_left"] + joints["hip_right"]),
        "wheel_centre": wheel_centre,
    })
    return Occupant(
        name=name, sex=sex, mass=float(mass), stature=float(stature),
        sitting_height=float(sitting_height),
        segments=tuple(segs[n] for n in SEGMENT_NAMES),
        joints={k: _frozen(joints[k]) for k in JOINT_NAMES},
        landmarks={k: _frozen(v) for k, v in landmarks.items()},
        wheel_radius=R, wheel_axis=_frozen(wheel_axis), method=method)


# ------------------------------------------------------------------------------------------------
# validation
def _check_number(field_name: str, value, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise AnthropometryError(f"{field_name}: {value!r} is not a number (expected {unit})")
    v = float(value)
    if not math.isfinite(v):
        raise AnthropometryError(f"{field_name}: {v} is not a finite number (expected {unit})")
    return v


def _check_sex(sex) -> str:
    if isinstance(sex, str):
        s = sex.strip().lower()
        if s in ("male", "m"):
            return "male"
        if s in ("female", "f"):
            return "female"
    raise AnthropometryError(f"occupant.sex: {sex!r} is not one of 'male', 'female' (or 'm', 'f')")


def _validate(mass, stature, sex, sitting_height) -> tuple[float, float, str, float | None]:
    m = _check_number("occupant.mass_kg", mass, "kg")
    if m <= 0:
        raise AnthropometryError(f"occupant.mass_kg: {mass!r} is not a positive mass")
    lo, hi = MASS_RANGE_KG
    if not lo <= m <= hi:
        raise AnthropometryError(f"occupant.mass_kg: {m:g} kg is outside the supported range "
                                 f"{lo:g}..{hi:g} kg")
    h = _check_number("occupant.stature_m", stature, "m")
    if h <= 0:
        raise AnthropometryError(f"occupant.stature_m: {stature!r} is not a positive length")
    lo, hi = STATURE_RANGE_M
    if not lo <= h <= hi:
        hint = " (centimetres given? stature is in metres)" if 100 * lo <= h <= 100 * hi else ""
        raise AnthropometryError(f"occupant.stature_m: {h:g} m is outside the supported range "
                                 f"{lo:.2f}..{hi:.2f} m{hint}")
    s = _check_sex(sex)
    bmi = m / h ** 2
    lo, hi = BMI_RANGE
    if not lo <= bmi <= hi:
        raise AnthropometryError(f"occupant.mass_kg: {m:g} kg at stature {h:g} m is BMI {bmi:.1f} "
                                 f"kg/m^2, outside {lo:g}..{hi:g}: refused as absurd")
    sh = None
    if sitting_height is not None:
        sh = _check_number("occupant.sitting_height_m", sitting_height, "m")
        lo, hi = SITTING_RATIO_RANGE
        if not lo * h <= sh <= hi * h:
            raise AnthropometryError(
                f"occupant.sitting_height_m: {sh:g} m is {sh / h:.3f} of stature {h:g} m, outside "
                f"{lo:.2f}..{hi:.2f} of stature")
    return m, h, s, sh


# ------------------------------------------------------------------------------------------------
# public constructors
def custom_occupant(mass: float, stature: float, sex: str, sitting_height: float | None = None,
                    name: str = "custom") -> Occupant:
    """Occupant of the given body mass (kg), stature (m) and sex, by the scaling method.

    sitting_height (m) defaults to stature x the ANSUR II P50 ratio of that sex (0.5231 male,
    0.5271 female; peer_data.json anthropometry.percentiles_ansur_ii).
    Raises AnthropometryError naming the field for non-numbers, NaN, out-of-range values
    (mass 30..200 kg, stature 1.30..2.20 m, sitting height 0.40..0.60 of stature, BMI 13..60).
    """
    if not isinstance(name, str) or not name.strip():
        raise AnthropometryError(f"occupant.name: {name!r} is not a non-empty string")
    m, h, s, sh = _validate(mass, stature, sex, sitting_height)
    if sh is None:
        p50 = data.ANSUR_II[s]["P50"]
        sh = h * p50["sitting_height_m"] / p50["stature_m"]
    return _assemble(name, s, m, h, sh, scaled_ellipsoids(s, m, h, sh),
                     method="scaled from thesis M50 (Table 12/13), Table 4 posture x stature ratio")


def occupant_from_preset(name: str) -> Occupant:
    """'M50': the thesis' occupant (77.3 kg, 1.7549 m; Table 12, Table 13, Table 4 as printed).

    'F05', 'M95' (and 'F50', 'M05'): ANSUR II female P5 / male P95 (P50 / P5) stature, mass and
    sitting height, built by :func:`custom_occupant`'s scaling method.
    """
    key = name.strip().upper() if isinstance(name, str) else None
    if key not in PRESETS:
        raise AnthropometryError(f"occupant.preset: unknown preset {name!r}; valid presets: "
                                 f"{', '.join(PRESETS)}")
    if key == "M50":
        return _assemble("M50", "male", data.THESIS_BODY_MASS_KG, M50_STATURE_M,
                         M50_SITTING_HEIGHT_M, _m50_ellipsoids(),
                         method="thesis Table 12 / Table 13 as printed, Table 4 posture")
    sex, pct = _PRESET_SOURCES[key]
    p = data.ANSUR_II[sex][pct]
    occ = custom_occupant(p["mass_kg"], p["stature_m"], sex, p["sitting_height_m"], name=key)
    return occ
