"""Generate the project's URDF colliders and their meshes (run: ``python urdf/make_assets.py``).

Every file in ``urdf/`` is written by this script, so the geometry can be re-made and changed
in one place. Units: metres, z up. Static bodies have mass 0 (PyBullet treats them as fixed).

- ``box_tank.urdf``      open-top tank, inner 1.0 x 1.0 x 0.8 m, walls 0.1 m thick (the
                         report's "box scene"); inner floor at z = 0, inner x, y in [0, 1]
- ``closed_tank.urdf``   the same tank 1 m high with a lid (stress tests: nothing can leave)
- ``peer_tank.urdf``     open-top tank, inner 4 x 1.5 x 3 m (SPlisHSPlasH DamBreakModel)
- ``dam_tank.urdf``      a narrow tank for the Martin & Moyce dam break, inner 0.6 x 0.12 x 0.3 m
- ``pool.urdf``          swimming pool with a shallow end and steps, a concave triangle mesh
                         (``meshes/pool.obj``), inner 2.0 x 1.0 m, rim 0.8 m above the deep end
- ``cylinder.urdf``, ``sphere.urdf``, ``ramp.urdf`` (wedge, ``meshes/ramp.obj``),
  ``box_with_hole.urdf`` (a block with a square through-hole): obstacles
- ``slanted_wall.urdf``  a plate tilted 30 degrees from vertical (water runs down it)
- ``cube.urdf``, ``ball.urdf``  rigid bodies (mass set by the scene's density)
- ``mesh_cube.urdf``     the 0.1 m cube as a closed OBJ mesh (``meshes/cube.obj``, outward
                         winding), a convex mesh body
- ``swimmer.urdf``       an eel: 7 boxes 60 x 25 x 30 mm in a row along x, 4 mm apart, the
                         head the base, joined by 6 revolute joints about z (``j1`` behind the
                         head .. ``j6``); its masses come from the scene's density
- ``arm_tank.urdf``      four walls of 6 mm boxes, inner 0.65 x 0.9 x 0.25 m and no floor: the
                         arm scene stands it on pybullet_data's plane, which is its floor (a
                         floor of its own on the plane would be two walls, both counted, a
                         floor thinner than the kernel's reach)
- ``swim_tank.urdf``     a long tank for the swimmer, inner 1.8 x 0.5 x 0.3 m, walls 20 mm
- ``paddle.urdf``        a post on a fixed base and a 0.1 x 0.02 x 0.1 m paddle turning about
                         the post's axis z on joint ``hinge``
- ``cup.urdf``           a cup (inner 60 x 60 x 70 mm, walls 5 mm) hanging from joint ``tilt``
                         about y at its lip: tilting it pours over that lip (scenes/pour.toml)
- ``glass.urdf``         an open glass, inner 90 x 90 x 110 mm, walls 5 mm
- ``table.urdf``         a table top 0.6 x 0.4 m, its top face at z = 0
- ``plate.urdf``         a plate 0.5 x 0.5 m, 50 mm thick, its top face at z = 0: the walls of
                         the periodic channels (scenes/poiseuille.toml, scenes/couette.toml)
- ``spheric2_tank.urdf`` SPHERIC test 2 (the MARIN dam break; Kleefsman et al. 2005): a closed
                         tank, inner 3.22 x 1.0 x 1.0 m, walls 50 mm, and the box obstacle
                         0.161 x 0.403 x 0.161 m at x 0.6635-0.8245 m, centred across
                         (scenes/spheric2.toml)
"""
from __future__ import annotations

import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def box_visual_collision(size, xyz=(0, 0, 0), rpy=(0, 0, 0)):
    s = " ".join(f"{v:g}" for v in size)
    o = f'<origin xyz="{" ".join(f"{v:g}" for v in xyz)}" rpy="{" ".join(f"{v:g}" for v in rpy)}"/>'
    geom = f"<geometry><box size=\"{s}\"/></geometry>"
    return f"    <collision>{o}{geom}</collision>\n    <visual>{o}{geom}</visual>\n"


def urdf(name, body, mass=0.0, inertia=1.0):
    return (f'<?xml version="1.0"?>\n<robot name="{name}">\n  <link name="base">\n'
            f'    <inertial><mass value="{mass:g}"/><inertia ixx="{inertia:g}" ixy="0" ixz="0" '
            f'iyy="{inertia:g}" iyz="0" izz="{inertia:g}"/></inertial>\n'
            f"{body}  </link>\n</robot>\n")


def tank(name, lx, ly, lz, t=0.1, floor=True):
    """Open-top tank: floor top at z=0, inner [0, lx] x [0, ly], walls up to z=lz (without
    ``floor``: the four walls only, standing on whatever is below, e.g. a plane)."""
    parts = (box_visual_collision((lx + 2 * t, ly + 2 * t, t), (lx / 2, ly / 2, -t / 2))
             if floor else "")
    parts += box_visual_collision((t, ly + 2 * t, lz), (-t / 2, ly / 2, lz / 2))
    parts += box_visual_collision((t, ly + 2 * t, lz), (lx + t / 2, ly / 2, lz / 2))
    parts += box_visual_collision((lx, t, lz), (lx / 2, -t / 2, lz / 2))
    parts += box_visual_collision((lx, t, lz), (lx / 2, ly + t / 2, lz / 2))
    return urdf(name, parts)


def closed_tank(name, lx, ly, lz, t=0.1):
    """A tank with a lid: nothing leaves it except by tunnelling (stress tests)."""
    body = tank(name, lx, ly, lz, t).split('<link name="base">')[1].split("  </link>")[0]
    body = body.split("</inertial>\n", 1)[1]
    body += box_visual_collision((lx + 2 * t, ly + 2 * t, t), (lx / 2, ly / 2, lz + t / 2))
    return urdf(name, body)


def spheric2_tank():
    """SPHERIC test 2's tank and obstacle (Kleefsman et al. 2005, J. Comput. Phys. 206:363;
    the geometry of the Lethe example built on the MARIN data): x from the wall the water runs
    to, the reservoir against x = 3.22."""
    body = closed_tank("spheric2_tank", 3.22, 1.0, 1.0, t=0.05)
    body = body.split("</inertial>\n", 1)[1].split("  </link>")[0]
    body += box_visual_collision((0.161, 0.403, 0.161), ((0.6635 + 0.8245) / 2, 0.5, 0.0805))
    return urdf("spheric2_tank", body)


def write_obj(path, verts, faces):
    with open(path, "w") as f:
        f.write("# generated by urdf/make_assets.py\n")
        for v in verts:
            f.write("v {:g} {:g} {:g}\n".format(*v))
        for fc in faces:
            f.write("f " + " ".join(str(i + 1) for i in fc) + "\n")


def quad(verts, faces, a, b, c, d):
    """Append quad a-b-c-d (counter-clockwise seen from the side the normal points to)."""
    i = len(verts)
    verts.extend([a, b, c, d])
    faces.extend([(i, i + 1, i + 2), (i, i + 2, i + 3)])


def pool_mesh():
    """Pool basin, inner x in [0, 2], y in [0, 1], rim at z = 0.8: deep end floor at z = 0
    (x < 1), steps at z = 0.1 and 0.2, shallow end floor at z = 0.4 (x > 1.4); normals point
    into the basin (the mesh is static, so PyBullet treats it as a two-sided concave mesh)."""
    V, F = [], []
    rim = 0.8
    ly = 1.0
    # floor profile along x: (x0, x1, z)
    prof = [(0.0, 1.0, 0.0), (1.0, 1.2, 0.1), (1.2, 1.4, 0.2), (1.4, 2.0, 0.4)]
    for k, (x0, x1, z) in enumerate(prof):
        quad(V, F, (x0, 0, z), (x1, 0, z), (x1, ly, z), (x0, ly, z))  # floor tread, +z
        if k + 1 < len(prof):  # riser up to the next tread, facing -x (into the deep end)
            zn = prof[k + 1][2]
            quad(V, F, (x1, 0, z), (x1, 0, zn), (x1, ly, zn), (x1, ly, z))
    x_end = prof[-1][1]
    # end walls
    quad(V, F, (0, 0, prof[0][2]), (0, ly, prof[0][2]), (0, ly, rim), (0, 0, rim))  # x=0, +x
    quad(V, F, (x_end, 0, prof[-1][2]), (x_end, 0, rim), (x_end, ly, rim),
         (x_end, ly, prof[-1][2]))  # x=2, -x
    # side walls y=0 (+y) and y=ly (-y), one quad per floor segment
    for x0, x1, z in prof:
        quad(V, F, (x0, 0, z), (x0, 0, rim), (x1, 0, rim), (x1, 0, z))
        quad(V, F, (x0, ly, z), (x1, ly, z), (x1, ly, rim), (x0, ly, rim))
    return V, F


def ramp_mesh(lx=0.3, ly=0.3, lz=0.15):
    """Wedge: a right prism, slope rising along +x from z=0 to z=lz; centred in x, y."""
    x0, x1, y0, y1 = -lx / 2, lx / 2, -ly / 2, ly / 2
    V = [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0), (x1, y0, lz), (x1, y1, lz)]
    F = [(0, 2, 1), (0, 3, 2), (1, 2, 5), (1, 5, 4), (0, 1, 4), (3, 5, 2), (0, 4, 5), (0, 5, 3)]
    return V, F


def mesh_urdf(name, mesh, mass=0.0, concave=True):
    flags = ' concave="yes"' if concave else ""
    geom = f'<geometry><mesh filename="{mesh}" scale="1 1 1"/></geometry>'
    body = (f"    <collision{flags}><origin xyz=\"0 0 0\"/>{geom}</collision>\n"
            f"    <visual><origin xyz=\"0 0 0\"/>{geom}</visual>\n")
    return urdf(name, body, mass)


def cube_mesh(a=0.1):
    """A closed cube of edge ``a`` centred at the origin, faces wound outward."""
    h = a / 2
    V = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    # vertex k = 4 ix + 2 iy + iz; each face counter-clockwise seen from outside
    F = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
         (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    return V, F


def chain(name, links, joints):
    """A URDF of ``links`` [(name, collision xml, mass)] joined by ``joints`` [(name, type,
    parent, child, xyz, axis, limit)]."""
    out = [f'<?xml version="1.0"?>\n<robot name="{name}">\n']
    for ln, body, mass in links:
        out.append(f'  <link name="{ln}">\n    <inertial><mass value="{mass:g}"/><inertia '
                   f'ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>\n'
                   f'{body}  </link>\n')
    for jn, kind, parent, child, xyz, axis, limit in joints:
        out.append(f'  <joint name="{jn}" type="{kind}"><parent link="{parent}"/>'
                   f'<child link="{child}"/><origin xyz="{" ".join(f"{v:g}" for v in xyz)}"/>'
                   f'<axis xyz="{" ".join(f"{v:g}" for v in axis)}"/><limit lower="{-limit:g}" '
                   f'upper="{limit:g}" effort="100" velocity="20"/></joint>\n')
    out.append("</robot>\n")
    return "".join(out)


def swimmer(n=7, length=0.06, width=0.025, height=0.03, gap=0.004):
    """The eel: the head (base) at the origin, each segment behind the last along -x."""
    links = [("head", box_visual_collision((length, width, height)), 1.0)]
    joints = []
    for k in range(1, n):
        links.append((f"seg{k}", box_visual_collision((length, width, height),
                                                      (-length / 2, 0, 0)), 1.0))
        parent = "head" if k == 1 else f"seg{k - 1}"
        x = -(length / 2 + gap) if k == 1 else -(length + gap)
        joints.append((f"j{k}", "revolute", parent, f"seg{k}", (x, 0, 0), (0, 0, 1), 1.2))
    return chain("swimmer", links, joints)


def paddle():
    """A post (the base, fixed) and a paddle on a revolute joint about z at its top."""
    links = [("post", box_visual_collision((0.02, 0.02, 0.1), (0, 0, 0.05)), 0.0),
             ("paddle", box_visual_collision((0.1, 0.02, 0.1), (0.06, 0, 0)), 1.0)]
    joints = [("hinge", "revolute", "post", "paddle", (0, 0, 0.05), (0, 0, 1), 3.0)]
    return chain("paddle", links, joints)


def cup(w=0.06, d=0.07, t=0.005):
    """A cup on a hinge at its lip: the base ``stand`` (no geometry) and the open box ``cup``
    (inner w x w x d, walls t) hanging from joint ``tilt`` about y at the top of its +x wall's
    outer face, so that tilting it (q > 0) pours over that lip, which stays in place."""
    h = d + t
    body = (box_visual_collision((t, w + 2 * t, h), (-t / 2, 0, -h / 2))
            + box_visual_collision((t, w + 2 * t, h), (-(w + 1.5 * t), 0, -h / 2))
            + box_visual_collision((w, t, h), (-(w / 2 + t), w / 2 + t / 2, -h / 2))
            + box_visual_collision((w, t, h), (-(w / 2 + t), -(w / 2 + t / 2), -h / 2))
            + box_visual_collision((w, w, t), (-(w / 2 + t), 0, -(d + t / 2))))
    links = [("stand", "", 0.0), ("cup", body, 0.1)]
    joints = [("tilt", "revolute", "stand", "cup", (0, 0, 0), (0, 1, 0), 3.0)]
    return chain("cup", links, joints)


def main():
    os.makedirs(os.path.join(HERE, "meshes"), exist_ok=True)
    files = {
        "box_tank.urdf": tank("box_tank", 1.0, 1.0, 0.8),
        "closed_tank.urdf": closed_tank("closed_tank", 1.0, 1.0, 1.0),
        "peer_tank.urdf": tank("peer_tank", 4.0, 1.5, 3.0, t=0.2),
        "dam_tank.urdf": tank("dam_tank", 0.6, 0.12, 0.3, t=0.05),
        "spheric2_tank.urdf": spheric2_tank(),
        "cylinder.urdf": urdf("cylinder", "    <collision><geometry><cylinder radius=\"0.08\" "
                              "length=\"0.4\"/></geometry></collision>\n    <visual><geometry>"
                              "<cylinder radius=\"0.08\" length=\"0.4\"/></geometry></visual>\n"),
        "sphere.urdf": urdf("sphere", "    <collision><geometry><sphere radius=\"0.1\"/>"
                            "</geometry></collision>\n    <visual><geometry><sphere "
                            "radius=\"0.1\"/></geometry></visual>\n"),
        "box_with_hole.urdf": urdf("box_with_hole",
                                   box_visual_collision((0.3, 0.08, 0.3), (0, 0.11, 0))
                                   + box_visual_collision((0.3, 0.08, 0.3), (0, -0.11, 0))
                                   + box_visual_collision((0.3, 0.14, 0.08), (0, 0, 0.11))
                                   + box_visual_collision((0.3, 0.14, 0.08), (0, 0, -0.11))),
        "slanted_wall.urdf": urdf("slanted_wall", box_visual_collision(
            (0.05, 1.0, 1.0), (0, 0, 0), (0, math.radians(30), 0))),
        "cube.urdf": urdf("cube", box_visual_collision((0.1, 0.1, 0.1)), mass=1.0,
                          inertia=1.0 / 600),
        "ball.urdf": urdf("ball", "    <collision><geometry><sphere radius=\"0.05\"/>"
                          "</geometry></collision>\n    <visual><geometry><sphere "
                          "radius=\"0.05\"/></geometry></visual>\n", mass=1.0, inertia=1e-3),
        "pool.urdf": mesh_urdf("pool", "meshes/pool.obj"),
        "ramp.urdf": mesh_urdf("ramp", "meshes/ramp.obj", concave=False),
        "mesh_cube.urdf": mesh_urdf("mesh_cube", "meshes/cube.obj", mass=1.0, concave=False),
        "arm_tank.urdf": tank("arm_tank", 0.65, 0.9, 0.25, t=0.006, floor=False),
        "swim_tank.urdf": tank("swim_tank", 1.8, 0.5, 0.3, t=0.02),
        "swimmer.urdf": swimmer(),
        "paddle.urdf": paddle(),
        "cup.urdf": cup(),
        "glass.urdf": tank("glass", 0.09, 0.09, 0.11, t=0.005),
        "table.urdf": urdf("table", box_visual_collision((0.6, 0.4, 0.04), (0.1, 0, -0.02))),
        "plate.urdf": urdf("plate", box_visual_collision((0.5, 0.5, 0.05), (0, 0, -0.025))),
    }
    for name, text in files.items():
        with open(os.path.join(HERE, name), "w") as f:
            f.write(text)
    write_obj(os.path.join(HERE, "meshes", "pool.obj"), *pool_mesh())
    write_obj(os.path.join(HERE, "meshes", "ramp.obj"), *ramp_mesh())
    write_obj(os.path.join(HERE, "meshes", "cube.obj"), *cube_mesh())
    print(f"wrote {len(files)} URDFs and 3 meshes to {HERE}")


if __name__ == "__main__":
    main()
