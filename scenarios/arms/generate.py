#!/usr/bin/env python3
"""Writes the shipped arms' URDF files from their published parameters.

Run from anywhere: `python3 scenarios/arms/generate.py`. The files are committed; this script
is how they were made and how to check them. Every number comes from the source named beside
it; the conversion from standard Denavit-Hartenberg (DH) parameters to URDF is:

  DH frame {i} = {i-1} Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)  (theta_i: the joint, or its
  fixed offset for a prismatic joint whose d_i is the joint). URDF link i's frame is
  {i-1} Rz(theta_i) [Tz(q_i) for a prismatic joint], so joint i+1's <origin> in link i is
  xyz = (a_i, 0, d_i) (d_i = 0 for a prismatic joint), rpy = (alpha_i, 0, 0), then Rz of a
  fixed theta offset; and link i's centre of mass and inertia tensor, given in DH frame {i},
  become <inertial> <origin xyz="D_i r_i" rpy="alpha_i 0 0"> with the tensor unchanged.
"""
import math
from pathlib import Path

HERE = Path(__file__).resolve().parent
PI = math.pi
DEG = PI / 180


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return [[1, 0, 0], [0, c, -s], [0, s, c]]


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def rpy(r):
    """URDF roll-pitch-yaw of a rotation matrix (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    pitch = math.atan2(-r[2][0], math.hypot(r[0][0], r[1][0]))
    roll = math.atan2(r[2][1], r[2][2])
    yaw = math.atan2(r[1][0], r[0][0])
    return [roll, pitch, yaw]


def num(x):
    x = 0.0 if abs(x) < 1e-15 else x
    return repr(float(x))


def vec(v):
    return " ".join(num(x) for x in v)


def dh_urdf(name, header, joints, tip_name="tool0"):
    """joints: dicts with kind, theta (offset), d, a, alpha, m, r (in {i}), I (Ixx Iyy Izz
    [Ixy Iyz Ixz]) and limit (lower, upper, effort, velocity), note."""
    out = ['<?xml version="1.0"?>', f"<!-- {name}: written by scenarios/arms/generate.py; do not edit by hand. -->"]
    out += [f"<!-- {line} -->" if line else "" for line in header]
    out.append(f'<robot name="{name}">')
    out.append('  <link name="base_link"/>')
    parent = "base_link"
    prev = None  # (a, d, alpha) of the previous DH row
    for i, j in enumerate(joints, start=1):
        link = f"link{i}"
        if prev is None:
            xyz, rot = [0.0, 0.0, 0.0], [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
        else:
            a, d, alpha = prev
            xyz, rot = [a, 0.0, d], rot_x(alpha)
        if j["kind"] == "prismatic" and j.get("theta", 0.0) != 0.0:
            rot = matmul(rot, rot_z(j["theta"]))
        d_body = j["d"] if j["kind"] == "revolute" else 0.0
        # The centre of mass r (DH frame {i}) in link i's frame: Trans(a, 0, d) Rx(alpha) r.
        rx = rot_x(j["alpha"])
        r = j["r"]
        com = [j["a"] + sum(rx[0][k] * r[k] for k in range(3)),
               sum(rx[1][k] * r[k] for k in range(3)),
               d_body + sum(rx[2][k] * r[k] for k in range(3))]
        I = list(j["I"]) + [0.0] * (6 - len(j["I"]))
        ixx, iyy, izz, ixy, iyz, ixz = I
        out.append(f'  <link name="{link}">')
        if j.get("note"):
            out.append(f'    <!-- {j["note"]} -->')
        out.append("    <inertial>")
        out.append(f'      <origin xyz="{vec(com)}" rpy="{vec([j["alpha"], 0, 0])}"/>')
        out.append(f'      <mass value="{num(j["m"])}"/>')
        out.append(f'      <inertia ixx="{num(ixx)}" ixy="{num(ixy)}" ixz="{num(ixz)}" iyy="{num(iyy)}" iyz="{num(iyz)}" izz="{num(izz)}"/>')
        out.append("    </inertial>")
        # A simple visual: a cylinder along the joint axis.
        out.append("    <visual>")
        out.append('      <geometry><cylinder radius="0.04" length="0.08"/></geometry>')
        out.append("    </visual>")
        out.append("  </link>")
        lo, hi, effort, velocity = j["limit"]
        kind = j["kind"]
        out.append(f'  <joint name="joint{i}" type="{kind}">')
        out.append(f'    <parent link="{parent}"/>')
        out.append(f'    <child link="{link}"/>')
        out.append(f'    <origin xyz="{vec(xyz)}" rpy="{vec(rpy(rot))}"/>')
        out.append('    <axis xyz="0 0 1"/>')
        out.append(f'    <limit lower="{num(lo)}" upper="{num(hi)}" effort="{num(effort)}" velocity="{num(velocity)}"/>')
        out.append("  </joint>")
        parent = link
        prev = (j["a"], d_body, j["alpha"])
    a, d, alpha = prev
    out.append(f'  <link name="{tip_name}"/>')
    out.append(f'  <joint name="{tip_name}_fixed" type="fixed">')
    out.append(f'    <parent link="{parent}"/>')
    out.append(f'    <child link="{tip_name}"/>')
    out.append(f'    <origin xyz="{vec([a, 0.0, d])}" rpy="{vec([alpha, 0, 0])}"/>')
    out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


# PUMA 560: standard DH and the Armstrong-Khatib-Burdick inertial parameters as commonly used,
# from P. Corke's Robotics Toolbox model mdl_puma560 (B. Armstrong, O. Khatib, J. Burdick,
# "The explicit dynamic model and inertial parameters of the PUMA 560 arm", ICRA 1986; the
# kinematics with the 0.15005 m shoulder offset as in the toolbox). Joint ranges qlim of that
# model. Not in URDF, so not here: motor (armature) inertia Jm G^2 and friction B, Tc.
PUMA = [
    dict(kind="revolute", d=0.0, a=0.0, alpha=PI / 2, m=0.0, r=[0, 0, 0],
         I=[0.0, 0.35, 0.0],
         note="AKB give only Iyy = 0.35 kg m^2 (about the joint axis) for link 1; its other moments do not enter the dynamics (link 1 only turns about its axis)",
         limit=(-160 * DEG, 160 * DEG, 0, 0)),
    dict(kind="revolute", d=0.0, a=0.4318, alpha=0.0, m=17.4, r=[-0.3638, 0.006, 0.2275],
         I=[0.13, 0.524, 0.539], limit=(-45 * DEG, 225 * DEG, 0, 0)),
    dict(kind="revolute", d=0.15005, a=0.0203, alpha=-PI / 2, m=4.8, r=[-0.0203, -0.0141, 0.070],
         I=[0.066, 0.086, 0.0125], limit=(-225 * DEG, 45 * DEG, 0, 0)),
    dict(kind="revolute", d=0.4318, a=0.0, alpha=PI / 2, m=0.82, r=[0, 0.019, 0],
         I=[1.8e-3, 1.3e-3, 1.8e-3], limit=(-110 * DEG, 170 * DEG, 0, 0)),
    dict(kind="revolute", d=0.0, a=0.0, alpha=-PI / 2, m=0.34, r=[0, 0, 0],
         I=[0.3e-3, 0.4e-3, 0.3e-3], limit=(-100 * DEG, 100 * DEG, 0, 0)),
    dict(kind="revolute", d=0.0, a=0.0, alpha=0.0, m=0.09, r=[0, 0, 0.032],
         I=[0.15e-3, 0.15e-3, 0.04e-3], limit=(-266 * DEG, 266 * DEG, 0, 0)),
]
PUMA_HEADER = [
    "PUMA 560 (Unimation), 6 revolute joints.",
    "Kinematics: standard DH of P. Corke, Robotics Toolbox, mdl_puma560 (a2 = 0.4318, a3 = 0.0203, d3 = 0.15005, d4 = 0.4318 m).",
    "Inertial parameters: B. Armstrong, O. Khatib, J. Burdick, 'The explicit dynamic model and inertial",
    "parameters of the PUMA 560 arm', IEEE ICRA 1986, as tabulated in mdl_puma560 (masses, centres of mass",
    "in the DH link frames, principal inertias about the centres of mass). Joint ranges: qlim of mdl_puma560.",
    "Omitted (URDF has no place for them): motor armature inertia and joint friction.",
    "effort = velocity = 0: not given by the source; armcheck reads a non-positive value as no limit.",
]

# Stanford arm (Scheinman): P. Corke, Robotics Toolbox mdl_stanford / Stanford.py: kinematics
# from Stanford AIM-177 Fig. 2.3, masses, centres of mass and inertias from R. Paul, "Robot
# manipulators: mathematics, programming and control", 1981, Tables 6.5, 6.6.
CM = 0.01
STANFORD = [
    dict(kind="revolute", d=0.412, a=0.0, alpha=-PI / 2, m=9.29, r=[0, 0.0175, -0.1105],
         I=[0.276, 0.255, 0.071], limit=(-170 * DEG, 170 * DEG, 0, 0)),
    dict(kind="revolute", d=0.154, a=0.0, alpha=PI / 2, m=5.01, r=[0, -1.054 * CM, 0],
         I=[0.108, 0.018, 0.100], limit=(-170 * DEG, 170 * DEG, 0, 0),
         note="centre of mass y = -1.054 in the toolbox: read as cm (1.054 m lies outside the arm)"),
    dict(kind="prismatic", theta=-PI / 2, d=0.0, a=0.0203, alpha=0.0, m=4.25,
         r=[0, 0, -6.447 * CM], I=[2.51, 2.51, 0.006], limit=(12 * 0.0254, 50 * 0.0254, 0, 0),
         note="the boom; centre of mass z = -6.447 in the toolbox: read as cm; stroke 12 to 50 in"),
    dict(kind="revolute", d=0.0, a=0.0, alpha=-PI / 2, m=1.08, r=[0, 0.092, -0.054],
         I=[0.002, 0.001, 0.001], limit=(-170 * DEG, 170 * DEG, 0, 0)),
    dict(kind="revolute", d=0.0, a=0.0, alpha=PI / 2, m=0.63, r=[0, 0.566 * CM, 0.003],
         I=[0.003, 0.003, 0.0004], limit=(-90 * DEG, 90 * DEG, 0, 0),
         note="centre of mass y = 0.566 in the toolbox: read as cm; inertia of the toolbox's stanford.m table (0.003 0.003 0.0004), physical, where Stanford.py has 0.003 0.0004 0"),
    dict(kind="revolute", d=0.263, a=0.0, alpha=0.0, m=0.51, r=[0, 0, 1.554 * CM],
         I=[0.013, 0.013, 0.0003], limit=(-170 * DEG, 170 * DEG, 0, 0),
         note="centre of mass z = 1.554 in the toolbox: read as cm"),
]
STANFORD_HEADER = [
    "Stanford arm (V. Scheinman), 5 revolute joints and 1 prismatic (the boom, joint 3).",
    "Kinematics: standard DH of P. Corke, Robotics Toolbox, mdl_stanford / Stanford.py (Stanford AIM-177, Fig. 2.3).",
    "Masses, centres of mass, inertias: R. Paul, 'Robot manipulators: mathematics, programming and control',",
    "MIT Press 1981, Tables 6.5 and 6.6, as tabulated in the toolbox. Centres of mass the toolbox gives as",
    "1.054, 6.447, 0.566 and 1.554 (metres there) lie outside an arm of about 1.3 m reach: they are read as",
    "centimetres here (each marked below). Omitted: armature inertia Jm. effort = velocity = 0: not given.",
]

# UR5e: Universal Robots, "DH parameters for calculations of kinematics and dynamics"
# (universal-robots.com, UR5e row): d, a, alpha, masses and centres of mass (in the DH
# frames); inertia tensors about the centres of mass in the DH axes from Universal Robots'
# ROS 2 description, config/ur5e/physical_parameters.yaml; effort and velocity limits from its
# config/ur5e/joint_limits.yaml (UR5e user manual), positions +-360 deg (elbow +-180 deg there).
UR5E = [
    dict(kind="revolute", d=0.1625, a=0.0, alpha=PI / 2, m=3.761, r=[0, -0.02561, 0.00193],
         I=[0.00700210, 0.00648091, 0.00657286, 0.00000073, 0.00049994, -0.00001053],
         limit=(-2 * PI, 2 * PI, 150.0, PI)),
    dict(kind="revolute", d=0.0, a=-0.425, alpha=0.0, m=8.058, r=[0.2125, 0, 0.11336],
         I=[0.01505885, 0.33388086, 0.33247207, -0.00005400, -0.00000181, 0.00000563],
         limit=(-2 * PI, 2 * PI, 150.0, PI)),
    dict(kind="revolute", d=0.0, a=-0.3922, alpha=0.0, m=2.846, r=[0.15, 0, 0.0265],
         I=[0.00399632, 0.07879254, 0.07848510, -0.00001365, -0.00000660, 0.00137272],
         limit=(-PI, PI, 150.0, PI)),
    dict(kind="revolute", d=0.1333, a=0.0, alpha=PI / 2, m=1.37, r=[0, -0.0018, 0.01634],
         I=[0.00165491, 0.00135962, 0.00126279, -0.00000282, 0.00010157, -0.00000438],
         limit=(-2 * PI, 2 * PI, 28.0, PI)),
    dict(kind="revolute", d=0.0997, a=0.0, alpha=-PI / 2, m=1.3, r=[0, 0.0018, 0.01634],
         I=[0.00135617, 0.00127827, 0.00096614, -0.00000274, -0.00005048, 0.00000444],
         limit=(-2 * PI, 2 * PI, 28.0, PI)),
    dict(kind="revolute", d=0.0996, a=0.0, alpha=0.0, m=0.365, r=[0, 0, -0.001159],
         I=[0.00018694, 0.00018908, 0.00025756, 0.00000006, -0.00000092, -0.00000017],
         limit=(-2 * PI, 2 * PI, 28.0, PI)),
]
UR5E_HEADER = [
    "UR5e (Universal Robots), 6 revolute joints.",
    "Kinematics, masses, centres of mass: Universal Robots, 'DH parameters for calculations of kinematics and",
    "dynamics', universal-robots.com, UR5e row (centres of mass in the DH link frames).",
    "Inertia tensors (about the centres of mass, DH axes): Universal Robots ROS 2 description,",
    "config/ur5e/physical_parameters.yaml. Limits: its config/ur5e/joint_limits.yaml (effort 150/150/150/28/28/28",
    "N m, velocity 180 deg/s, positions +-360 deg, the elbow +-180 deg).",
]


def planar_urdf(name, header, links):
    """A planar chain about +Z as URDF: links (length, mass, com, inertia) as [arm] links."""
    out = ['<?xml version="1.0"?>', f"<!-- {name}: written by scenarios/arms/generate.py; do not edit by hand. -->"]
    out += [f"<!-- {line} -->" for line in header]
    out.append(f'<robot name="{name}">')
    out.append('  <link name="base_link"/>')
    parent, x = "base_link", 0.0
    for i, (length, mass, com, inertia) in enumerate(links, start=1):
        out.append(f'  <link name="link{i}">')
        out.append("    <inertial>")
        out.append(f'      <origin xyz="{num(com)} 0 0"/>')
        out.append(f'      <mass value="{num(mass)}"/>')
        out.append(f'      <inertia ixx="{num(inertia)}" ixy="0" ixz="0" iyy="{num(inertia)}" iyz="0" izz="{num(inertia)}"/>')
        out.append("    </inertial>")
        out.append("    <visual>")
        out.append(f'      <origin xyz="{num(length / 2)} 0 0"/>')
        out.append(f'      <geometry><box size="{num(length)} {num(0.1 * length)} {num(0.1 * length)}"/></geometry>')
        out.append("    </visual>")
        out.append("  </link>")
        out.append(f'  <joint name="j{i}" type="continuous">')
        out.append(f'    <parent link="{parent}"/>')
        out.append(f'    <child link="link{i}"/>')
        out.append(f'    <origin xyz="{num(x)} 0 0"/>')
        out.append('    <axis xyz="0 0 1"/>')
        out.append("  </joint>")
        parent, x = f"link{i}", length
    out.append('  <link name="tip"/>')
    out.append('  <joint name="tip_fixed" type="fixed">')
    out.append(f'    <parent link="{parent}"/>')
    out.append('    <child link="tip"/>')
    out.append(f'    <origin xyz="{num(x)} 0 0"/>')
    out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


P1 = [(0.30, 30.0, 0.15, 0.225), (0.32, 19.2, 0.16, 0.16)]
P3_LINKS = None  # read from the TOML below so the two stay one source


def p3_links():
    import tomllib
    data = tomllib.loads((HERE.parent / "p3-3r-circle.toml").read_text())
    return [(l["length"], l["mass"], l["com"], l["inertia"]) for l in data["arm"]["links"]]


def main():
    files = {
        "puma560.urdf": dh_urdf("puma560", PUMA_HEADER, PUMA),
        "stanford.urdf": dh_urdf("stanford_arm", STANFORD_HEADER, STANFORD),
        "ur5e.urdf": dh_urdf("ur5e", UR5E_HEADER, UR5E),
        "p1-2r.urdf": planar_urdf("p1_2r", ["P1's planar 2R arm (thesis Table 3.1), as scenarios/p1-2r-three-points.toml."], P1),
        "p3-3r.urdf": planar_urdf("p3_3r", ["P3's planar 3R arm, as scenarios/p3-3r-circle.toml."], p3_links()),
    }
    for name, text in files.items():
        (HERE / name).write_text(text)
        print("wrote", HERE / name)


if __name__ == "__main__":
    main()
