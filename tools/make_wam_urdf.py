#!/usr/bin/env python3
"""Writes configs/wam4.urdf and configs/wam7.urdf from the Barrett WAM facts below.

Run once from the project root:  python3 tools/make_wam_urdf.py
The URDFs are committed; nothing at build or test time runs this script.

Sources (copied here so that the project does not depend on any outside file):
  kinematics, inertials: BarrettTechnology/libbarrett config/wam4.conf, config/wam7w.conf
    (standard DH, A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i); COM and inertia at the COM
    with axes of DH frame i; libbarrett lists products of inertia +int(xy dm), the URDF
    tensor convention is I_xy = -int(xy dm), so the off-diagonals are negated here).
  friction: Mitrovic et al. ICRA 2010, Table I  (<dynamics damping="B" friction="b_c"/>).
  position limits: Barrett WAM user guide ranges; velocity limits: motor no-load speed /
    transmission (an upper bound, Barrett publishes none); effort: puck peak current x
    transmission (personalrobotics/owd).

DH -> URDF mapping (docs/design.md): URDF link i is the frame D_{i-1} Rz(q_i), so joint i
turns about its own z axis, and joint i+1 sits at F_i = Tz(d_i) Tx(a_i) Rx(alpha_i), i.e.
origin xyz = (a_i, 0, d_i), rpy = (alpha_i, 0, 0). Link i's inertial is given in DH frame
i = L_i F_i: inertial origin xyz = (a_i, 0, d_i) + Rx(alpha_i) com_i, rpy = (alpha_i, 0, 0).
"""
import math
import os

PI2 = math.pi / 2
A = [0.0, 0.0, 0.045, -0.045, 0.0, 0.0, 0.0]
ALPHA = [-PI2, PI2, -PI2, PI2, -PI2, PI2, 0.0]
D = [0.0, 0.0, 0.55, 0.0, 0.3, 0.0, 0.0609]
NAMES = ["j1_base_yaw", "j2_shoulder_pitch", "j3_shoulder_twist", "j4_elbow",
         "j5_wrist_yaw", "j6_wrist_pitch", "j7_palm_twist"]

# (mass, com in DH frame i, listed inertia [xx, yy, zz, Pxy, Pxz, Pyz] at COM)
LINKS_COMMON = [
    (10.7677, [-4.43e-3, 121.89e-3, -0.66e-3],
     [0.13488033, 0.11328369, 0.0904633, -0.00213041, -0.00012485, 0.00068555]),
    (3.8749, [-2.37e-3, 31.06e-3, 15.42e-3],
     [0.02140958, 0.01377875, 0.01558906, 0.00027172, 0.00002461, -0.0018192]),
    (1.8023, [-38.26e-3, 207.51e-3, 0.03e-3],
     [0.05911077, 0.0032455, 0.05927043, -0.00249612, 0.00000738, -0.00001767]),
]
LINK4_4DOF = (1.0651, [10.95e-3, -0.03e-3, 140.54e-3],
              [0.01848577, 0.01891658, 0.00197517, 0.00000219, -0.00160868, 0.00000515])
LINKS_WRIST = [
    (2.17266212, [0.00553408, 0.00006822, 0.11927695],
     [0.01067491, 0.01058659, 0.00282036, 0.00004503, -0.00135557, -0.00011002]),
    (0.35655692, [0.00005483, 0.02886286, 0.00148493],
     [0.00037112, 0.00019434, 0.00038209, -0.00000008, -0.00000003, -0.00001613]),
    (0.40915886, [-0.00005923, -0.01686123, 0.02419052],
     [0.00054889, 0.00023846, 0.00045133, 0.00000019, -0.0000001, -0.0000443]),
    (0.0754827, [0.00014836, 0.00007252, -0.00335185],
     [0.00003911, 0.00003877, 0.00007614, 0.00000019, 0.0, 0.0]),
]
B_VISC = [1.142, 0.946, 0.309, 0.255, 0.025, 0.039, 0.004]
B_COUL = [2.516, 2.581, 2.038, 0.956, 0.323, 0.315, 0.066]
Q_LO = [-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0]
Q_HI = [2.6, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0]
QD_MAX = [2.39, 3.55, 5.96, 5.57, 19.83, 19.83, 38.11]
TAU_MAX = [82.1, 109.5, 65.2, 31.2, 12.4, 12.4, 2.2]


def rx(alpha, v):
    c, s = math.cos(alpha), math.sin(alpha)
    return [v[0], c * v[1] - s * v[2], s * v[1] + c * v[2]]


def f(x):
    return repr(float(x))


def urdf(n, links, tool_xyz, tool_rpy, name):
    out = [f'<?xml version="1.0"?>',
           f'<!-- Barrett WAM {n}-DoF, written by tools/make_wam_urdf.py (see its docstring for sources). -->',
           f'<!-- Base frame = shoulder centre (DH frame 0): z up along J1, x towards the paper\'s targets. -->',
           f'<robot name="{name}">', '  <link name="base"/>']
    parent = "base"
    for i in range(n):
        link = f"link{i + 1}"
        if i == 0:
            oxyz, orpy = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        else:
            oxyz, orpy = [A[i - 1], 0.0, D[i - 1]], [ALPHA[i - 1], 0.0, 0.0]
        out.append(f'  <joint name="{NAMES[i]}" type="revolute">')
        out.append(f'    <parent link="{parent}"/>')
        out.append(f'    <child link="{link}"/>')
        out.append(f'    <origin xyz="{" ".join(map(f, oxyz))}" rpy="{" ".join(map(f, orpy))}"/>')
        out.append('    <axis xyz="0 0 1"/>')
        out.append(f'    <limit lower="{f(Q_LO[i])}" upper="{f(Q_HI[i])}" velocity="{f(QD_MAX[i])}" effort="{f(TAU_MAX[i])}"/>')
        out.append(f'    <dynamics damping="{f(B_VISC[i])}" friction="{f(B_COUL[i])}"/>')
        out.append('  </joint>')
        m, com, (ixx, iyy, izz, pxy, pxz, pyz) = links[i]
        c = rx(ALPHA[i], com)
        ixyz = [A[i] + c[0], c[1], D[i] + c[2]]
        out.append(f'  <link name="{link}">')
        out.append('    <inertial>')
        out.append(f'      <origin xyz="{" ".join(map(f, ixyz))}" rpy="{f(ALPHA[i])} 0.0 0.0"/>')
        out.append(f'      <mass value="{f(m)}"/>')
        # tensor convention: off-diagonals are minus the listed products of inertia
        out.append(f'      <inertia ixx="{f(ixx)}" ixy="{f(-pxy)}" ixz="{f(-pxz)}" iyy="{f(iyy)}" iyz="{f(-pyz)}" izz="{f(izz)}"/>')
        out.append('    </inertial>')
        out.append('  </link>')
        parent = link
    out.append('  <joint name="tool_joint" type="fixed">')
    out.append(f'    <parent link="{parent}"/>')
    out.append('    <child link="tool"/>')
    out.append(f'    <origin xyz="{" ".join(map(f, tool_xyz))}" rpy="{" ".join(map(f, tool_rpy))}"/>')
    out.append('  </joint>')
    out.append('  <link name="tool"/>')
    out.append('</robot>')
    return "\n".join(out) + "\n"


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    cfg = os.path.join(here, "..", "configs")
    # 4-DoF tool: DH frame 4 then Tz(0.36) (libbarrett wam4.conf toolplate).
    t4 = [A[3], 0.0, D[3]]
    t4 = [t4[0] + rx(ALPHA[3], [0, 0, 0.36])[0], rx(ALPHA[3], [0, 0, 0.36])[1], t4[2] + rx(ALPHA[3], [0, 0, 0.36])[2]]
    with open(os.path.join(cfg, "wam4.urdf"), "w") as fh:
        fh.write(urdf(4, LINKS_COMMON + [LINK4_4DOF], t4, [ALPHA[3], 0.0, 0.0], "wam4"))
    # 7-DoF tool: DH frame 7 itself (palm plate), F_7 = Tz(d7), alpha7 = 0.
    with open(os.path.join(cfg, "wam7.urdf"), "w") as fh:
        fh.write(urdf(7, LINKS_COMMON + LINKS_WRIST, [A[6], 0.0, D[6]], [ALPHA[6], 0.0, 0.0], "wam7"))


if __name__ == "__main__":
    main()
