#!/usr/bin/env python3
"""Writes half_cheetah.urdf and ant.urdf from the MuJoCo models' published dimensions.

The URDF twins of robots/mujoco/*.xml: same bodies, joints, capsules, ranges and damping; masses
and inertias computed from the capsules the way MuJoCo's `inertiafromgeom` does (solid capsules
of uniform density; the half-cheetah rescaled to 14 kg in total like `settotalmass`).
Run from anywhere: `python3 robots/urdf/generate.py`. Needs only the standard library.
"""
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return [[c, 0, s], [0, 1, 0], [-s, 0, c]]


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def transpose(a):
    return [[a[j][i] for j in range(3)] for i in range(3)]


def capsule(radius, half, density):
    """Mass and principal inertia (perpendicular, axial) of a solid capsule about its centre."""
    mc = density * math.pi * radius**2 * 2 * half
    ms = density * 4.0 / 3.0 * math.pi * radius**3
    axial = mc * radius**2 / 2 + ms * 2 * radius**2 / 5
    perp = mc * (radius**2 / 4 + (2 * half) ** 2 / 12) + ms * (2 * radius**2 / 5 + half**2 + 3 * half * radius / 4)
    return mc + ms, perp, axial


def sphere(radius, density):
    m = density * 4.0 / 3.0 * math.pi * radius**3
    return m, 2 * m * radius**2 / 5


class Geom:
    """A capsule (rotation R maps z onto its axis) or a sphere, at `pos` in the link frame."""

    def __init__(self, kind, pos, rpy, radius, half=0.0):
        self.kind, self.pos, self.rpy, self.radius, self.half = kind, pos, rpy, radius, half

    def rotation(self):
        r, p, y = self.rpy
        assert r == 0
        return mat_mul(rot_z(y), rot_y(p))

    def mass_inertia(self, density):
        if self.kind == "sphere":
            m, i = sphere(self.radius, density)
            return m, [[i, 0, 0], [0, i, 0], [0, 0, i]]
        m, perp, axial = capsule(self.radius, self.half, density)
        d = [[perp, 0, 0], [0, perp, 0], [0, 0, axial]]
        rot = self.rotation()
        return m, mat_mul(mat_mul(rot, d), transpose(rot))

    def xml(self):
        o = f'<origin xyz="{fmt(self.pos)}" rpy="{fmt(self.rpy)}"/>'
        if self.kind == "sphere":
            g = f'<sphere radius="{self.radius}"/>'
        else:
            g = f'<capsule radius="{self.radius}" length="{2 * self.half:.6g}"/>'
        return f"      <collision>\n        {o}\n        <geometry>{g}</geometry>\n      </collision>\n"


def fmt(v):
    return " ".join(f"{x:.6g}" for x in v)


def inertial(geoms, density, mass_scale=1.0):
    """Mass, centre of mass and inertia about it (link axes) of a set of geoms."""
    parts = [(g.mass_inertia(density), g.pos) for g in geoms]
    mass = sum(m for (m, _), _ in parts)
    com = [sum(m * p[i] for (m, _), p in parts) / mass for i in range(3)]
    inertia = [[0.0] * 3 for _ in range(3)]
    for (m, i_c), p in parts:
        d = [p[k] - com[k] for k in range(3)]
        dd = sum(x * x for x in d)
        for a in range(3):
            for b in range(3):
                inertia[a][b] += i_c[a][b] + m * ((dd if a == b else 0.0) - d[a] * d[b])
    s = mass_scale
    return mass * s, com, [[v * s for v in row] for row in inertia]


def inertial_xml(mass, com, i):
    return (
        "      <inertial>\n"
        f'        <origin xyz="{fmt(com)}" rpy="0 0 0"/>\n'
        f'        <mass value="{mass:.6g}"/>\n'
        f'        <inertia ixx="{i[0][0]:.6g}" ixy="{i[0][1]:.6g}" ixz="{i[0][2]:.6g}" '
        f'iyy="{i[1][1]:.6g}" iyz="{i[1][2]:.6g}" izz="{i[2][2]:.6g}"/>\n'
        "      </inertial>\n"
    )


def link_xml(name, geoms, density, scale=1.0):
    body = f'  <link name="{name}">\n'
    if geoms:
        body += inertial_xml(*inertial(geoms, density, scale))
        body += "".join(g.xml() for g in geoms)
    return body + "  </link>\n"


def joint_xml(name, kind, parent, child, xyz, axis=None, limit=None, damping=None, effort=0.0):
    s = f'  <joint name="{name}" type="{kind}">\n'
    s += f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    s += f'    <origin xyz="{fmt(xyz)}" rpy="0 0 0"/>\n'
    if axis is not None:
        s += f'    <axis xyz="{fmt(axis)}"/>\n'
    if limit is not None:
        s += f'    <limit lower="{limit[0]:.6g}" upper="{limit[1]:.6g}" effort="{effort:g}" velocity="100"/>\n'
    if damping is not None:
        s += f'    <dynamics damping="{damping:g}" friction="0"/>\n'
    return s + "  </joint>\n"


def half_cheetah():
    r = 0.046
    cap = lambda pos, angle, half: Geom("capsule", pos, [0, angle, 0], r, half)
    torso = [cap([0, 0, 0], math.pi / 2, 0.5), cap([0.6, 0, 0.1], 0.87, 0.15)]
    legs = [
        # name, parent, body pos, geom pos, geom angle, half-length, range, damping, gear
        ("bthigh", "torso", [-0.5, 0, 0], [0.1, 0, -0.13], -3.8, 0.145, (-0.52, 1.05), 6, 120),
        ("bshin", "bthigh", [0.16, 0, -0.25], [-0.14, 0, -0.07], -2.03, 0.15, (-0.785, 0.785), 4.5, 90),
        ("bfoot", "bshin", [-0.28, 0, -0.14], [0.03, 0, -0.097], -0.27, 0.094, (-0.4, 0.785), 3, 60),
        ("fthigh", "torso", [0.5, 0, 0], [-0.07, 0, -0.12], 0.52, 0.133, (-1, 0.7), 4.5, 120),
        ("fshin", "fthigh", [-0.14, 0, -0.24], [0.065, 0, -0.09], -0.6, 0.106, (-1.2, 0.87), 3, 60),
        ("ffoot", "fshin", [0.13, 0, -0.18], [0.045, 0, -0.07], -0.6, 0.07, (-0.5, 0.5), 1.5, 30),
    ]
    geoms = {"torso": torso}
    for name, _, _, gpos, angle, half, *_ in legs:
        geoms[name] = [cap(gpos, angle, half)]
    total = sum(inertial(g, 1000.0)[0] for g in geoms.values())
    scale = 14.0 / total
    out = [HEADER_CHEETAH, '<robot name="half_cheetah">\n']
    out.append('  <link name="world"/>\n  <link name="rootx_slider"/>\n  <link name="rootz_slider"/>\n')
    out.append(link_xml("torso", torso, 1000.0, scale))
    for name, *_ in legs:
        out.append(link_xml(name, geoms[name], 1000.0, scale))
    big = (-1000, 1000)
    out.append(joint_xml("rootx", "prismatic", "world", "rootx_slider", [0, 0, 0], [1, 0, 0], big, 0))
    out.append(joint_xml("rootz", "prismatic", "rootx_slider", "rootz_slider", [0, 0, 0], [0, 0, 1], big, 0))
    out.append(joint_xml("rooty", "continuous", "rootz_slider", "torso", [0, 0, 0.7], [0, 1, 0], None, 0))
    for name, parent, pos, _, _, _, rng, damping, gear in legs:
        out.append(joint_xml(name, "revolute", parent, name, pos, [0, 1, 0], rng, damping, gear))
    out.append("</robot>\n")
    return "".join(out)


def ant():
    r, density = 0.08, 5.0
    dirs = {1: (1, 1), 2: (-1, 1), 3: (-1, -1), 4: (1, -1)}
    names = {1: "front_left_leg", 2: "front_right_leg", 3: "back_leg", 4: "right_back_leg"}
    ankle_axis = {1: (-1, 1, 0), 2: (1, 1, 0), 3: (-1, 1, 0), 4: (1, 1, 0)}
    ankle_range = {1: (30, 70), 2: (-70, -30), 3: (-70, -30), 4: (30, 70)}

    def segment(dx, dy, length):
        # A capsule from the origin to length * (dx, dy, 0): centre halfway, axis in the plane.
        yaw = math.atan2(dy, dx)
        end = [length * dx, length * dy, 0.0]
        half = math.hypot(*end) / 2
        return Geom("capsule", [e / 2 for e in end], [0, math.pi / 2, yaw], r, half)

    out = [HEADER_ANT, '<robot name="ant">\n']
    out.append(link_xml("torso", [Geom("sphere", [0, 0, 0], [0, 0, 0], 0.25)], density))
    joints = []
    for k in range(1, 5):
        dx, dy = dirs[k]
        out.append(link_xml(names[k], [segment(dx, dy, 0.2)], density))
        out.append(link_xml(f"aux_{k}", [segment(dx, dy, 0.2)], density))
        out.append(link_xml(f"lower_leg_{k}", [segment(dx, dy, 0.4)], density))
        joints.append(joint_xml(f"{names[k]}_weld", "fixed", "torso", names[k], [0, 0, 0]))
        lo, hi = (math.radians(a) for a in ankle_range[k])
        joints.append(joint_xml(f"hip_{k}", "revolute", names[k], f"aux_{k}", [0.2 * dx, 0.2 * dy, 0],
                                [0, 0, 1], (math.radians(-30), math.radians(30)), 1, 150))
        joints.append(joint_xml(f"ankle_{k}", "revolute", f"aux_{k}", f"lower_leg_{k}", [0.2 * dx, 0.2 * dy, 0],
                                ankle_axis[k], (lo, hi), 1, 150))
    out.extend(joints)
    out.append("</robot>\n")
    return "".join(out)


HEADER_CHEETAH = """<?xml version="1.0"?>
<!--
  HalfCheetah for the Rapier backend: the URDF twin of robots/mujoco/half_cheetah.xml, written by
  robots/urdf/generate.py. Planar: a fixed `world` link, then the root chain prismatic `rootx`,
  prismatic `rootz` and continuous `rooty` (massless slider links), so that
  qpos = [rootx, rootz, rooty, bthigh, bshin, bfoot, fthigh, fshin, ffoot] as in MuJoCo.
  Capsules of radius 0.046; masses from the capsules at uniform density, 14 kg in total.
  Not expressible in URDF and set by mac_rapier::robots::half_cheetah_options(): joint stiffness,
  armature 0.1, gears (given here as `effort`), friction 0.4.
-->
"""

HEADER_ANT = """<?xml version="1.0"?>
<!--
  Ant for the Rapier backend: the URDF twin of robots/mujoco/ant.xml, written by
  robots/urdf/generate.py. Load it with a floating base (mac_rapier::robots::ant_options()):
  qpos = [x, y, z, qw, qx, qy, qz, hip_1, ankle_1, ..., hip_4, ankle_4] as in MuJoCo.
  Capsules of radius 0.08, torso sphere of radius 0.25, density 5 (masses from the geometry).
  The leg bodies front_left_leg, front_right_leg, back_leg, right_back_leg are welded to the torso
  (fixed joints `*_weld`), carrying the `aux` capsules. Armature 1 and the gears (given here as
  `effort`) are set by the options.
-->
"""

if __name__ == "__main__":
    for name, text in [("half_cheetah.urdf", half_cheetah()), ("ant.urdf", ant())]:
        with open(os.path.join(HERE, name), "w") as f:
            f.write(text)
        print("wrote", name)
