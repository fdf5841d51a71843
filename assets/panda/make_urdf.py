#!/usr/bin/env python3
"""Writes assets/panda/panda.urdf: our own Franka Emika Panda description.

Facts: the published joint origins, axes and limits (position, velocity, effort), link
masses and centres of mass. Ours: the primitive geometry (white rounded links, dark joint
caps, the hand with two fingers) and plausible inertias (solid cylinders of link size).
Collision shapes only on the hand and fingers: the arm moves in free space.
Run from the repository root: python3 assets/panda/make_urdf.py
"""
import math

pi = math.pi
W, D = "panda_white", "panda_dark"


def origin(xyz, rpy=(0, 0, 0)):
    return f'<origin xyz="{xyz[0]:.4f} {xyz[1]:.4f} {xyz[2]:.4f}" rpy="{rpy[0]:.6f} {rpy[1]:.6f} {rpy[2]:.6f}"/>'


def visual(xyz, rpy, geometry, mat):
    return f"    <visual>\n      {origin(xyz, rpy)}\n      <geometry>{geometry}</geometry>\n      <material name=\"{mat}\"/>\n    </visual>\n"


def cyl(xyz, rpy, r, l, mat):
    return visual(xyz, rpy, f'<cylinder radius="{r}" length="{l}"/>', mat)


def sph(xyz, r, mat):
    return visual(xyz, (0, 0, 0), f'<sphere radius="{r}"/>', mat)


def box(xyz, size, mat):
    return visual(xyz, (0, 0, 0), f'<box size="{size[0]} {size[1]} {size[2]}"/>', mat)


def colbox(xyz, size):
    return f"    <collision>\n      {origin(xyz)}\n      <geometry><box size=\"{size[0]} {size[1]} {size[2]}\"/></geometry>\n    </collision>\n"


def seg(a, b, r, mat, rounded=True):
    """A cylinder from a to b in the link frame, with spheres at the ends when rounded.
    URDF rpy is R = Rz(yaw) Ry(pitch) Rx(roll); roll = asin(-uy), pitch = atan2(ux, uz)
    turns the cylinder's z axis onto the unit direction u."""
    d = [b[i] - a[i] for i in range(3)]
    length = math.sqrt(sum(x * x for x in d))
    c = [(a[i] + b[i]) / 2 for i in range(3)]
    ux, uy, uz = [x / length for x in d]
    s = cyl(c, (math.asin(-uy), math.atan2(ux, uz), 0), r, round(length, 4), mat)
    if rounded:
        s += sph(a, r, mat) + sph(b, r, mat)
    return s


def cap(xyz, axis, r, l):
    """A dark joint cap, 3 mm proud of the white link it sits on (no coincident surfaces
    for the renderer's depth test to flicker between)."""
    rpy = {"x": (0, pi / 2, 0), "y": (pi / 2, 0, 0), "z": (0, 0, 0)}[axis]
    return cyl(xyz, rpy, round(r + 0.003, 4), l, D)


def inertial(m, com, r, h):
    ixx = m * (3 * r * r + h * h) / 12
    izz = m * r * r / 2
    return (
        f"    <inertial>\n      {origin(com)}\n      <mass value=\"{m}\"/>\n"
        f"      <inertia ixx=\"{ixx:.6f}\" ixy=\"0\" ixz=\"0\" iyy=\"{ixx:.6f}\" iyz=\"0\" izz=\"{izz:.6f}\"/>\n    </inertial>\n"
    )


def finger(side):
    return (
        inertial(0.015, (0, side * 0.01, 0.02), 0.01, 0.04)
        + box((0, side * 0.0085, 0.025), (0.02, 0.017, 0.05), D)
        + colbox((0, side * 0.0085, 0.025), (0.02, 0.017, 0.05))
    )


LINKS = {
    "panda_link0": inertial(0.629769, (-0.041018, -0.00014, 0.049974), 0.09, 0.15)
    + box((-0.04, 0, 0.01), (0.26, 0.2, 0.02), D)
    + seg((0, 0, 0.02), (0, 0, 0.13), 0.09, W, False)
    + sph((0, 0, 0.13), 0.09, W),
    "panda_link1": inertial(4.970684, (0.003875, 0.002081, -0.1750), 0.06, 0.25)
    + seg((0, 0, -0.2), (0, 0, -0.05), 0.06, W)
    + cap((0, 0, 0), "y", 0.065, 0.14),
    "panda_link2": inertial(0.646926, (-0.003141, -0.02872, 0.003495), 0.06, 0.2)
    + seg((0, -0.04, 0), (0, -0.19, 0), 0.06, W)
    + cap((0, 0, 0), "z", 0.062, 0.12),
    "panda_link3": inertial(3.228604, (0.027518, 0.039252, -0.066502), 0.055, 0.2)
    + seg((0, 0, -0.14), (0, 0, -0.03), 0.055, W)
    + seg((0, 0, -0.02), (0.0825, 0, -0.02), 0.05, W)
    + cap((0.0825, 0, 0), "y", 0.058, 0.13),
    "panda_link4": inertial(3.587895, (-0.05317, 0.104419, 0.027454), 0.055, 0.3)
    + cap((0, 0, 0), "z", 0.058, 0.12)
    + seg((0, 0.04, 0), (-0.0825, 0.09, 0), 0.05, W)
    + seg((-0.0825, 0.09, 0), (-0.0825, 0.17, 0), 0.055, W),
    "panda_link5": inertial(1.225946, (-0.011953, 0.041065, -0.038437), 0.05, 0.25)
    + seg((0, 0, -0.22), (0, 0, -0.06), 0.055, W)
    + seg((0, 0.04, -0.04), (0, 0.04, -0.1), 0.045, W)
    + cap((0, 0, 0), "y", 0.05, 0.11),
    "panda_link6": inertial(1.666555, (0.060149, -0.014117, -0.010517), 0.05, 0.12)
    + cap((0, 0, 0), "z", 0.05, 0.1)
    + seg((0.01, 0, 0), (0.088, 0, 0), 0.045, W)
    + cap((0.088, 0, 0), "y", 0.045, 0.1),
    "panda_link7": inertial(0.735522, (0.010517, -0.004252, 0.061597), 0.045, 0.1)
    + cyl((0, 0, 0.05), (0, 0, 0), 0.045, 0.09, W)
    + cyl((0, 0, 0.1), (0, 0, 0), 0.04, 0.014, D),
    "panda_link8": "",
    "panda_hand": inertial(0.73, (0, 0, 0.04), 0.04, 0.08)
    + box((0, 0, 0.035), (0.05, 0.2, 0.065), W)
    + box((0, 0, 0.005), (0.06, 0.06, 0.01), D)
    + colbox((0, 0, 0.035), (0.05, 0.2, 0.065)),
    "panda_leftfinger": finger(1),
    "panda_rightfinger": finger(-1),
    "panda_tcp": "",
}

# name, type, parent, child, xyz, rpy, axis, (lower, upper, effort, velocity)
JOINTS = [
    ("panda_joint1", "revolute", "panda_link0", "panda_link1", (0, 0, 0.333), (0, 0, 0), (0, 0, 1), (-2.8973, 2.8973, 87, 2.175)),
    ("panda_joint2", "revolute", "panda_link1", "panda_link2", (0, 0, 0), (-pi / 2, 0, 0), (0, 0, 1), (-1.7628, 1.7628, 87, 2.175)),
    ("panda_joint3", "revolute", "panda_link2", "panda_link3", (0, -0.316, 0), (pi / 2, 0, 0), (0, 0, 1), (-2.8973, 2.8973, 87, 2.175)),
    ("panda_joint4", "revolute", "panda_link3", "panda_link4", (0.0825, 0, 0), (pi / 2, 0, 0), (0, 0, 1), (-3.0718, -0.0698, 87, 2.175)),
    ("panda_joint5", "revolute", "panda_link4", "panda_link5", (-0.0825, 0.384, 0), (-pi / 2, 0, 0), (0, 0, 1), (-2.8973, 2.8973, 12, 2.61)),
    ("panda_joint6", "revolute", "panda_link5", "panda_link6", (0, 0, 0), (pi / 2, 0, 0), (0, 0, 1), (-0.0175, 3.7525, 12, 2.61)),
    ("panda_joint7", "revolute", "panda_link6", "panda_link7", (0.088, 0, 0), (pi / 2, 0, 0), (0, 0, 1), (-2.8973, 2.8973, 12, 2.61)),
    ("panda_joint8", "fixed", "panda_link7", "panda_link8", (0, 0, 0.107), (0, 0, 0), None, None),
    ("panda_hand_joint", "fixed", "panda_link8", "panda_hand", (0, 0, 0), (0, 0, -pi / 4), None, None),
    ("panda_finger_joint1", "prismatic", "panda_hand", "panda_leftfinger", (0, 0, 0.0584), (0, 0, 0), (0, 1, 0), (0.0, 0.04, 20, 0.2)),
    ("panda_finger_joint2", "prismatic", "panda_hand", "panda_rightfinger", (0, 0, 0.0584), (0, 0, 0), (0, -1, 0), (0.0, 0.04, 20, 0.2)),
    ("panda_hand_tcp_joint", "fixed", "panda_hand", "panda_tcp", (0, 0, 0.1034), (0, 0, 0), None, None),
]


def main():
    out = [
        '<?xml version="1.0"?>',
        "<!-- Franka Emika Panda for qlmpvic, written by assets/panda/make_urdf.py: published kinematics,",
        "     limits, masses and centres of mass; our own primitive geometry and plausible inertias. -->",
        '<robot name="panda">',
        '  <material name="panda_white"><color rgba="0.93 0.93 0.92 1"/></material>',
        '  <material name="panda_dark"><color rgba="0.16 0.16 0.18 1"/></material>',
    ]
    for name, body in LINKS.items():
        out.append(f'  <link name="{name}">\n{body}  </link>' if body else f'  <link name="{name}"/>')
    for n, t, p, c, xyz, rpy, axis, lim in JOINTS:
        s = f'  <joint name="{n}" type="{t}">\n    <parent link="{p}"/>\n    <child link="{c}"/>\n'
        s += f'    <origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]:.10f} {rpy[1]:.10f} {rpy[2]:.10f}"/>\n'
        if axis:
            s += f'    <axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>\n'
        if lim:
            s += f'    <limit lower="{lim[0]}" upper="{lim[1]}" effort="{lim[2]}" velocity="{lim[3]}"/>\n'
        out.append(s + "  </joint>")
    out.append("</robot>")
    with open("assets/panda/panda.urdf", "w") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
