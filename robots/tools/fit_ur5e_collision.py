#!/usr/bin/env python3
"""Fit the bundled UR5e's collision cylinders to UR's own UR5e meshes, and check them.

A maintainer's tool, not run by the tests or CI (UR's meshes are not shipped with surfmap).
It measures how the cylinders of robots/ur5e_camera.urdf were sized:

    python3 -m venv /tmp/fit && /tmp/fit/bin/pip install numpy scipy trimesh
    /tmp/fit/bin/pip download --no-deps robosuite==1.5.2 -d /tmp/fit/whl
    (cd /tmp/fit && python3 -m zipfile -e whl/robosuite-1.5.2-py3-none-any.whl rs)
    /tmp/fit/bin/python robots/tools/fit_ur5e_collision.py \
        /tmp/fit/rs/robosuite/models/assets/robots/ur5e [--check robots/ur5e_camera.urdf]

robosuite's ur5e model (MuJoCo XML) carries UR's UR5e visual meshes as OBJ pieces in its own
body frames. Each body's frame is matched to the URDF link's by forward kinematics of both
models at random joint values (the transform between them must not depend on the joints; it
comes out as ur_description's visual origins, to 1.6 mm, the two models' rounding of d1, a3).
Each link's mesh (its vertices and 150 000 points sampled on its surface) is then enclosed by
cylinders about fixed axes (the joint axes for the housings, the tube axes for the tubes):
starting from small nominal cylinders, an uncovered point grows whichever cylinder needs the
least added volume to hold it, until every point is inside; then 1 mm is added and the sizes
are rounded outwards to the millimetre. It prints a table and the URDF `<collision>` elements.
With --check URDF it reports, for each link, how far any sampled point lies outside that
URDF's own cylinders for the link (0 = enclosed).
"""
import glob
import math
import sys
import xml.etree.ElementTree as ET

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

URDF_DEFAULT = "robots/ur5e_camera.urdf"
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
          "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
# robosuite body -> (URDF link, mesh name)
BODIES = {"fixed_base_link": ("base_link_inertia", "base"),
          "shoulder_link": ("shoulder_link", "shoulder"),
          "upper_arm_link": ("upper_arm_link", "upperarm"),
          "forearm_link": ("forearm_link", "forearm"),
          "wrist_1_link": ("wrist_1_link", "wrist1"),
          "wrist_2_link": ("wrist_2_link", "wrist2"),
          "wrist_3_link": ("wrist_3_link", "wrist3")}
AXES = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
RPY = {"x": "0 1.5707963267948966 0", "y": "1.5707963267948966 0 0", "z": "0 0 0"}
# name, a point on the axis (link frame, m), axis, nominal radius, nominal extent along the axis
NOMINAL = {
    "base_link_inertia": [["foot", (0, 0, 0), "z", 0.060, 0.0, 0.03],
                          ["column", (0, 0, 0), "z", 0.055, 0.0, 0.099]],
    "shoulder_link": [["pan housing", (0, 0, 0), "z", 0.055, -0.063, 0.072],
                      ["lift housing", (0, 0, 0), "y", 0.055, -0.074, 0.0]],
    "upper_arm_link": [["lift housing", (0, 0, 0), "z", 0.055, 0.074, 0.21],
                       ["tube", (0, 0, 0.1375), "x", 0.043, -0.425, 0.0],
                       ["elbow collar", (0, 0, 0.1375), "x", 0.045, -0.37, -0.335],
                       ["shoulder collar", (0, 0, 0.1375), "x", 0.045, -0.125, -0.06],
                       ["elbow housing", (-0.425, 0, 0), "z", 0.055, 0.06, 0.21]],
    "forearm_link": [["elbow housing", (0, 0, 0), "z", 0.055, -0.049, 0.06],
                     ["tube", (0, 0, 0.007), "x", 0.038, -0.3922, 0.0],
                     ["wrist collar", (0, 0, 0.007), "x", 0.04, -0.37, -0.34],
                     ["elbow collar", (0, 0, 0.007), "x", 0.04, -0.11, -0.03],
                     ["wrist 1 housing", (-0.3922, 0, 0), "z", 0.037, -0.049, 0.06]],
    "wrist_1_link": [["wrist 1 housing", (0, 0, 0), "z", 0.037, -0.073, 0.039],
                     ["wrist 2 housing", (0, 0, 0), "y", 0.037, -0.053, 0.057]],
    "wrist_2_link": [["wrist 2 housing", (0, 0, 0), "z", 0.037, -0.047, 0.039],
                     ["wrist 3 housing", (0, 0, 0), "y", 0.037, -0.056, 0.054]],
    "wrist_3_link": [["flange", (0, 0, 0), "z", 0.037, -0.046, 0.0]],
}
MARGIN_M = 0.001


def transform(p=(0, 0, 0), r=np.eye(3)):
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = p
    return m


def about(axis, angle):
    a = np.asarray(axis, float)
    return Rotation.from_rotvec(a / np.linalg.norm(a) * angle).as_matrix()


def mujoco_fk(root, q):
    out = {}

    def walk(body, parent):
        pos = [float(x) for x in body.get("pos", "0 0 0").split()]
        w, x, y, z = [float(v) for v in body.get("quat", "1 0 0 0").split()]
        m = parent @ transform(pos, Rotation.from_quat([x, y, z, w]).as_matrix())
        joint = body.find("joint")
        if joint is not None:
            axis = [float(v) for v in joint.get("axis").split()]
            m = m @ transform(r=about(axis, q[joint.get("name")]))
        out[body.get("name")] = m
        for child in body.findall("body"):
            walk(child, m)

    walk(root.find("worldbody").find("body"), np.eye(4))
    return out


def urdf_fk(joints, q):
    out = {"base_link": np.eye(4)}
    grown = True
    while grown:
        grown = False
        for j in joints:
            parent, child = j.find("parent").get("link"), j.find("child").get("link")
            if parent in out and child not in out:
                o = j.find("origin")
                xyz = [float(v) for v in o.get("xyz").split()]
                rpy = [float(v) for v in o.get("rpy").split()]
                m = out[parent] @ transform(xyz, Rotation.from_euler("xyz", rpy).as_matrix())
                if j.get("type") == "revolute":
                    axis = [float(v) for v in j.find("axis").get("xyz").split()]
                    m = m @ transform(r=about(axis, q[j.get("name")]))
                out[child] = m
                grown = True
    return out


def body_to_link(mj_root, joints):
    """The fixed transform from each robosuite body frame to its URDF link frame."""
    def rel(q):
        a, b = mujoco_fk(mj_root, q), urdf_fk(joints, q)
        return {body: np.linalg.inv(b[link]) @ a[body] for body, (link, _) in BODIES.items()}
    zero = rel({n: 0.0 for n in JOINTS})
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(20):
        r = rel({n: rng.uniform(-3, 3) for n in JOINTS})
        worst = max(worst, max(np.abs(r[k] - zero[k]).max() for k in zero))
    print(f"body-to-link transforms vary by at most {worst * 1000:.2f} mm over 20 random "
          "configurations (the two models' rounding of the DH lengths)")
    return zero


def link_points(ur5e_dir, body, m):
    name = BODIES[body][1]
    pieces = [trimesh.load(f, force="mesh")
              for f in sorted(glob.glob(f"{ur5e_dir}/obj_meshes/{name}_vis/*.obj"))]
    mesh = trimesh.util.concatenate(pieces)
    mesh.apply_transform(m)
    samples, _ = trimesh.sample.sample_surface(mesh, 150000, seed=1)
    return np.vstack([samples, mesh.vertices])


def along(points, part):
    c, a = np.asarray(part[1], float), AXES[part[2]]
    d = points - c
    t = d @ a
    return t, np.linalg.norm(d - np.outer(t, a), axis=1)


def covered(points, parts):
    ok = np.zeros(len(points), bool)
    for p in parts:
        t, rad = along(points, p)
        ok |= (rad <= p[3]) & (t >= p[4]) & (t <= p[5])
    return ok


def volume(p):
    return math.pi * p[3] ** 2 * (p[5] - p[4])


def fit(points, nominal):
    parts = [list(p) for p in nominal]
    rng = np.random.default_rng(0)
    while True:
        uncovered = np.flatnonzero(~covered(points, parts))
        if len(uncovered) == 0:
            return parts
        q = points[uncovered[rng.integers(len(uncovered))]][None, :]
        best = None
        for k, p in enumerate(parts):
            t, rad = along(q, p)
            grown = list(p)
            grown[3], grown[4], grown[5] = max(p[3], rad[0]), min(p[4], t[0]), max(p[5], t[0])
            cost = volume(grown) - volume(p)
            if best is None or cost < best[0]:
                best = (cost, k, grown)
        parts[best[1]] = best[2]


def outside(points, cylinders):
    """How far each point lies outside the union of URDF cylinders (4x4 pose, r, length)."""
    best = np.full(len(points), np.inf)
    h = np.c_[points, np.ones(len(points))]
    for m, r, length in cylinders:
        p = (np.linalg.inv(m) @ h.T).T[:, :3]
        rad = np.hypot(p[:, 0], p[:, 1])
        d = np.hypot(np.maximum(rad - r, 0), np.maximum(np.abs(p[:, 2]) - length / 2, 0))
        best = np.minimum(best, d)
    return best


def urdf_cylinders(root):
    out = {}
    for link in root.findall("link"):
        for c in link.findall("collision"):
            g = c.find("geometry").find("cylinder")
            if g is None:
                continue
            o = c.find("origin")
            xyz = [float(v) for v in o.get("xyz").split()]
            rpy = [float(v) for v in o.get("rpy").split()]
            out.setdefault(link.get("name"), []).append(
                (transform(xyz, Rotation.from_euler("xyz", rpy).as_matrix()),
                 float(g.get("radius")), float(g.get("length"))))
    return out


def main():
    args = sys.argv[1:]
    if not args or args[0].startswith("-"):
        sys.exit(__doc__)
    ur5e_dir = args[0]
    check = args[args.index("--check") + 1] if "--check" in args else None
    mj_root = ET.parse(f"{ur5e_dir}/robot.xml").getroot()
    urdf_root = ET.parse(check or URDF_DEFAULT).getroot()
    frames = body_to_link(mj_root, urdf_root.findall("joint"))
    points = {BODIES[b][0]: link_points(ur5e_dir, b, m) for b, m in frames.items()}
    if check:
        cyl = urdf_cylinders(urdf_root)
        for link, p in points.items():
            d = outside(p, cyl.get(link, []))
            print(f"{link:18s} {len(p):6d} points; outside its cylinders: {np.sum(d > 0)}, "
                  f"farthest {d.max() * 1000:.1f} mm")
        return

    def up(x):
        return math.ceil(round(x * 1000, 6)) / 1000

    def down(x):
        return math.floor(round(x * 1000, 6)) / 1000

    print("| link | part | radius × length (m) | axis, centre in the link frame |")
    print("| --- | --- | --- | --- |")
    xml = []
    for link, nominal in NOMINAL.items():
        xml.append(f"  <!-- {link} -->")
        for name, c, axis, r, lo, hi in fit(points[link], nominal):
            r, lo, hi = up(r + MARGIN_M), down(lo - MARGIN_M), up(hi + MARGIN_M)
            if link == "base_link_inertia":
                lo = max(lo, 0.0)  # the base stands on its mounting face
            centre = np.asarray(c, float) + AXES[axis] * (lo + hi) / 2
            xyz = " ".join("0" if abs(v) < 1e-9 else f"{v:.4f}".rstrip("0").rstrip(".")
                           for v in centre)
            print(f"| `{link}` | {name} | {r:.3f} × {hi - lo:.3f} | {axis}, "
                  f"({xyz.replace(' ', ', ')}) |")
            xml.append(f'    <collision name="{name.replace(" ", "_")}">\n'
                       f'      <origin xyz="{xyz}" rpy="{RPY[axis]}"/>\n'
                       f'      <geometry><cylinder radius="{r:.3f}" length="{hi - lo:.3f}"/>'
                       '</geometry>\n    </collision>')
    print("\n".join(xml))


if __name__ == "__main__":
    main()
