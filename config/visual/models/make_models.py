#!/usr/bin/env python3
"""Writes the shipped roadside meshes (OBJ + MTL) of the visual database.

Run from this directory: ./make_models.py. Units are metres, z up; objects stand on z = 0 with
their axis on the origin (x along the road when placed by station). The hood is in the vehicle
frame (x forward, y left, z up) with the origin at the CG. Sizes are the defaults of
docs/scenarios.md so that the manifest's height_m / radius_m are the modelled size.
"""
import math

def ring(r, z, n, phase=0.0):
    return [(r * math.cos(phase + 2 * math.pi * i / n), r * math.sin(phase + 2 * math.pi * i / n), z)
            for i in range(n)]

class Obj:
    def __init__(self):
        self.v, self.f = [], []   # faces: (material, [indices])
    def add(self, pts):
        base = len(self.v)
        self.v.extend(pts)
        return base
    def face(self, mat, idx):
        self.f.append((mat, idx))
    def frustum(self, mat, r0, z0, r1, z1, n, cap_top=True, cap_bottom=False):
        a = self.add(ring(r0, z0, n))
        if r1 > 0:
            b = self.add(ring(r1, z1, n))
            for i in range(n):
                j = (i + 1) % n
                self.face(mat, [a + i, a + j, b + j, b + i])
            if cap_top:
                self.face(mat, [b + i for i in range(n)])
        else:
            t = self.add([(0, 0, z1)])
            for i in range(n):
                self.face(mat, [a + i, a + (i + 1) % n, t])
        if cap_bottom:
            self.face(mat, [a + i for i in reversed(range(n))])
    def box(self, mat, x0, x1, y0, y1, z0, z1):
        b = self.add([(x, y, z) for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)])
        for q in ([0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]):
            self.face(mat, [b + i for i in q])
    def write(self, name, materials, comment):
        with open(name + ".mtl", "w") as m:
            m.write("# %s materials (written by make_models.py)\n" % name)
            for k, kd in materials.items():
                m.write("newmtl %s\nKd %.3f %.3f %.3f\n\n" % (k, *kd))
        with open(name + ".obj", "w") as o:
            o.write("# %s (written by make_models.py)\nmtllib %s.mtl\n" % (comment, name))
            for p in self.v:
                o.write("v %.4f %.4f %.4f\n" % p)
            cur = None
            for mat, idx in self.f:
                if mat != cur:
                    o.write("usemtl %s\n" % mat)
                    cur = mat
                o.write("f %s\n" % " ".join(str(i + 1) for i in idx))

# Traffic cone: 0.5 m high, base radius 0.15 m, square foot, orange with a white band.
c = Obj()
c.box("black", -0.17, 0.17, -0.17, 0.17, 0.0, 0.03)
c.frustum("orange", 0.15, 0.03, 0.105, 0.20, 16, cap_top=False)
c.frustum("white", 0.105, 0.20, 0.075, 0.30, 16, cap_top=False)
c.frustum("orange", 0.075, 0.30, 0.0, 0.50, 16)
c.write("cone", {"orange": (0.95, 0.35, 0.05), "white": (0.95, 0.95, 0.95), "black": (0.1, 0.1, 0.1)},
        "traffic cone, height 0.5 m, base radius 0.15 m")

# Delineator post: 1.0 m high, radius 0.05 m, white with a black band and a reflector.
p = Obj()
p.frustum("white", 0.05, 0.0, 0.05, 0.80, 8, cap_top=False)
p.frustum("black", 0.05, 0.80, 0.05, 0.92, 8, cap_top=False)
p.frustum("white", 0.05, 0.92, 0.05, 1.0, 8)
p.box("amber", -0.052, 0.052, -0.03, 0.03, 0.82, 0.90)
p.write("post", {"white": (0.9, 0.9, 0.9), "black": (0.08, 0.08, 0.08), "amber": (1.0, 0.6, 0.1)},
        "delineator post, height 1.0 m, radius 0.05 m")

# Round sign: a post of radius 0.05 m to 2.2 m with a 0.6 m plate (red rim, white face); the
# label is lettered on the face by drivesim-visual (the manifest's legend box).
s = Obj()
s.frustum("grey", 0.04, 0.0, 0.04, 1.6, 8)
n = 24
# The plate faces along -x (towards traffic coming along +x on the right-hand verge) and +x.
rim = s.add([(-0.05, 0.30 * math.cos(2 * math.pi * i / n), 1.9 + 0.30 * math.sin(2 * math.pi * i / n)) for i in range(n)])
inner = s.add([(-0.051, 0.24 * math.cos(2 * math.pi * i / n), 1.9 + 0.24 * math.sin(2 * math.pi * i / n)) for i in range(n)])
for i in range(n):
    j = (i + 1) % n
    s.face("red", [rim + i, rim + j, inner + j, inner + i])
s.face("white", [inner + i for i in range(n)])
back = s.add([(-0.045, 0.30 * math.cos(2 * math.pi * i / n), 1.9 + 0.30 * math.sin(2 * math.pi * i / n)) for i in range(n)])
s.face("grey", [back + i for i in reversed(range(n))])
s.write("sign", {"grey": (0.55, 0.55, 0.57), "red": (0.8, 0.05, 0.05), "white": (0.95, 0.95, 0.95),
                 "black": (0.05, 0.05, 0.05)},
        "round sign on a post, height 2.2 m, post radius 0.05 m")

# Tree: 8 m, trunk radius 0.25 m, two stacked crown cones.
t = Obj()
t.frustum("bark", 0.25, 0.0, 0.18, 2.5, 8)
t.frustum("leaves", 2.2, 2.0, 0.0, 6.0, 10, cap_bottom=True)
t.frustum("leaves2", 1.6, 4.2, 0.0, 8.0, 10, cap_bottom=True)
t.write("tree", {"bark": (0.35, 0.25, 0.15), "leaves": (0.13, 0.33, 0.12), "leaves2": (0.16, 0.38, 0.14)},
        "conifer, height 8 m, trunk radius 0.25 m")

# Hood of a mid-size sedan in the vehicle frame (CG origin): from the windscreen base at
# x = -0.05 m (under the dashboard's edge) to the nose at x = 2.05 m, 1.7 m wide, crowned.
h = Obj()
nx, ny = 8, 10
rows = []
for i in range(nx + 1):
    x = -0.05 + 2.10 * i / nx
    row = []
    for j in range(ny + 1):
        y = -0.85 + 1.70 * j / ny
        u = 2 * y / 1.70
        z = 0.40 - 0.24 * (i / nx) ** 1.8 - 0.05 * u * u
        row.append(h.add([(x, y, z)]))
    rows.append(row)
for i in range(nx):
    for j in range(ny):
        h.face("paint", [rows[i][j], rows[i][j + 1], rows[i + 1][j + 1], rows[i + 1][j]])
h.write("hood", {"paint": (0.50, 0.07, 0.08)}, "sedan hood, vehicle frame from the CG")
