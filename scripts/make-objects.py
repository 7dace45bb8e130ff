#!/usr/bin/env python3
"""Writes assets/objects/: 32 URDF objects (OBJ meshes) of shapes the procedural catalog never
makes, for the `objects` split of `pmsgp dataset --mesh-dir` (a detector is scored on objects it
was never trained on) and for anyone who wants a mesh folder to try `--mesh-dir` with.

Eight families, four of each, sizes and masses drawn from a fixed seed (the files are the same
on every run): rings (tori), mugs (a hollow revolved body with a handle), L-brackets, star
prisms, bananas (a tapered tube on an arc), bowls (a revolved shell), crosses, and wedges. Masses
are those of real objects of the kind (a 300 g mug, a 150 g banana, 20-120 g plastic parts), the
friction 0.5 (plastic and ceramic on rubber-free surfaces), in PyBullet's URDF form (the importer
reads `<inertial><mass>` and `<contact><lateral_friction>`).

`--set train` writes the training set instead (default assets/objects-train): 60 objects of ten
other families, six of each, from another seed, none of the eight above: hammers, spatulas, hex
nuts, pyramids (square frustums), crescents, eggs, dumbbells, chevrons, cones and pipe tees. They
are the meshes a detector trains on (`pmsgp dataset --mesh-split train`, issue 28), so that the
`objects` split measures new shapes, not meshes as such: the procedural catalog's objects are
exact convex pieces with printed textures, an imported mesh is one colour and decomposed by the
importer. The families are the kinds of hand tools, hardware and toy shapes of the grasping
benchmarks' object sets (YCB's tools, EGAD's varied geometry), chosen before any network was scored on them.

`--set train2` writes the second training set (default assets/objects-train2): 60 objects of ten
more families, none of the eighteen above nor a near copy of a held-out one: screwdrivers, flat
dog-bones, bottles, forks, H-beams, capsules, pucks, cartons, knobs and pencils; each written as
its convex parts, its mass from its volume and a material's density.

Usage: scripts/make-objects.py [--set objects|train|train2] [OUT_DIR]. Standard library only.
"""

import itertools
import math
import random
import sys
from pathlib import Path


def revolve(profile, n=32):
    """A closed surface of revolution about z from a profile [(r, z), ...] running from the axis
    (r = 0) round to the axis again."""
    verts, faces = [], []
    rings = []
    for r, z in profile:
        if r == 0:
            rings.append([len(verts)])
            verts.append((0.0, 0.0, z))
        else:
            ring = []
            for k in range(n):
                a = 2 * math.pi * k / n
                ring.append(len(verts))
                verts.append((r * math.cos(a), r * math.sin(a), z))
            rings.append(ring)
    for a, b in zip(rings, rings[1:]):
        if len(a) == 1 and len(b) == 1:
            continue
        for k in range(n):
            k2 = (k + 1) % n
            if len(a) == 1:
                faces.append((a[0], b[k2], b[k]))
            elif len(b) == 1:
                faces.append((a[k], a[k2], b[0]))
            else:
                faces.append((a[k], a[k2], b[k2]))
                faces.append((a[k], b[k2], b[k]))
    return verts, faces


def extrude(polygon, height):
    """A prism of a simple polygon [(x, y), ...] (counter-clockwise), from z = 0 to `height`,
    its caps fanned from the centroid (the shapes here are star-shaped about it)."""
    n = len(polygon)
    cx = sum(p[0] for p in polygon) / n
    cy = sum(p[1] for p in polygon) / n
    verts = [(x, y, 0.0) for x, y in polygon] + [(x, y, height) for x, y in polygon]
    verts += [(cx, cy, 0.0), (cx, cy, height)]
    bottom, top = 2 * n, 2 * n + 1
    faces = []
    for k in range(n):
        k2 = (k + 1) % n
        faces.append((k, k2, n + k2))
        faces.append((k, n + k2, n + k))
        faces.append((bottom, k2, k))
        faces.append((top, n + k, n + k2))
    return verts, faces


def tube(path, radii, n=16, closed=False, outward=False):
    """A tube of circular section along `path` [(x, y, z)], radius per point; capped unless
    `closed` (a loop). Its walls face inward unless `outward` (its caps face out either way):
    the objects and first training sets were written so, and keep their files; the second
    training set's tubes are outward-facing closed shells."""
    verts, faces, rings = [], [], []
    m = len(path)
    for i, (p, r) in enumerate(zip(path, radii)):
        a = path[(i + 1) % m] if closed or i + 1 < m else p
        b = path[i - 1] if closed or i > 0 else p
        t = [a[j] - b[j] for j in range(3)]
        tl = math.sqrt(sum(c * c for c in t)) or 1.0
        t = [c / tl for c in t]
        up = (0.0, 0.0, 1.0) if abs(t[2]) < 0.9 else (1.0, 0.0, 0.0)
        u = [t[1] * up[2] - t[2] * up[1], t[2] * up[0] - t[0] * up[2], t[0] * up[1] - t[1] * up[0]]
        ul = math.sqrt(sum(c * c for c in u))
        u = [c / ul for c in u]
        v = [t[1] * u[2] - t[2] * u[1], t[2] * u[0] - t[0] * u[2], t[0] * u[1] - t[1] * u[0]]
        ring = []
        for k in range(n):
            a_ = 2 * math.pi * k / n
            ring.append(len(verts))
            verts.append(tuple(p[j] + r * (math.cos(a_) * u[j] + math.sin(a_) * v[j]) for j in range(3)))
        rings.append(ring)
    pairs = list(zip(rings, rings[1:])) + ([(rings[-1], rings[0])] if closed else [])
    for a, b in pairs:
        for k in range(n):
            k2 = (k + 1) % n
            if outward:
                faces.append((a[k], b[k2], b[k]))
                faces.append((a[k], a[k2], b[k2]))
            else:
                faces.append((a[k], b[k], b[k2]))
                faces.append((a[k], b[k2], a[k2]))
    if not closed:
        for ring, p, flip in [(rings[0], path[0], True), (rings[-1], path[-1], False)]:
            c = len(verts)
            verts.append(tuple(p))
            for k in range(n):
                k2 = (k + 1) % n
                faces.append((c, ring[k2], ring[k]) if flip else (c, ring[k], ring[k2]))
    return verts, faces


def prism_between(outer, inner, height, closed=True):
    """A prism of the region between two polylines of as many points, from z = 0 to `height`:
    a loop with a hole (`closed`, e.g. a nut) or a strip with two end walls (e.g. a crescent).
    `outer` runs counter-clockwise, `inner` beside it point for point."""
    n = len(outer)
    assert len(inner) == n
    verts = [(x, y, 0.0) for x, y in outer] + [(x, y, height) for x, y in outer]
    verts += [(x, y, 0.0) for x, y in inner] + [(x, y, height) for x, y in inner]
    ob, ot, ib, it = 0, n, 2 * n, 3 * n
    faces = []
    for k in range(n if closed else n - 1):
        k2 = (k + 1) % n
        faces += [(ob + k, ob + k2, ot + k2), (ob + k, ot + k2, ot + k)]  # outer wall
        faces += [(ib + k, it + k2, ib + k2), (ib + k, it + k, it + k2)]  # inner wall
        faces += [(ot + k, ot + k2, it + k2), (ot + k, it + k2, it + k)]  # top
        faces += [(ob + k, ib + k2, ob + k2), (ob + k, ib + k, ib + k2)]  # bottom
    if not closed:
        for k, flip in [(0, True), (n - 1, False)]:
            quad = [(ob + k, ib + k, it + k), (ob + k, it + k, ot + k)]
            faces += [(a, c, b) for a, b, c in quad] if flip else quad
    return verts, faces


def frustum(polygon, height, top_scale):
    """A prism whose top is its base scaled by `top_scale` about the centroid (a pyramid's
    frustum), caps fanned from the centroid."""
    verts, faces = extrude(polygon, height)
    n = len(polygon)
    cx, cy = verts[2 * n][0], verts[2 * n][1]
    for k in range(n, 2 * n):
        x, y, z = verts[k]
        verts[k] = (cx + top_scale * (x - cx), cy + top_scale * (y - cy), z)
    return verts, faces


def cuboid(centre, size):
    """An axis-aligned box."""
    (cx, cy, cz), (sx, sy, sz) = centre, size
    verts = [(cx + sx / 2 * i, cy + sy / 2 * j, cz + sz / 2 * k) for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
             (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    return verts, faces


def along_x(mesh, x0=0.0, lift=0.0):
    """A mesh made about the z axis turned to lie along x, moved by `x0` and raised by `lift`."""
    verts, faces = mesh
    return [(z + x0, y, -x + lift) for x, y, z in verts], faces


def merge(*parts):
    verts, faces = [], []
    for v, f in parts:
        base = len(verts)
        verts += v
        faces += [tuple(i + base for i in t) for t in f]
    return verts, faces


def ring(rng):
    big, small = rng.uniform(0.025, 0.045), rng.uniform(0.006, 0.012)
    path = [(big * math.cos(2 * math.pi * k / 40), big * math.sin(2 * math.pi * k / 40), small) for k in range(40)]
    return tube(path, [small] * 40, closed=True), rng.uniform(0.03, 0.12)


def mug(rng):
    r, h, wall = rng.uniform(0.035, 0.045), rng.uniform(0.08, 0.10), 0.004
    body = revolve([(0, 0), (r, 0), (r, h), (r - wall, h), (r - wall, 0.006), (0, 0.006)])
    hr = h * 0.3
    handle = [(r + hr * 0.8 * math.sin(math.pi * k / 12) - 0.002, 0.0, h / 2 + hr * math.cos(math.pi * k / 12)) for k in range(13)]
    return merge(body, tube(handle, [0.006] * 13)), rng.uniform(0.25, 0.35)


def bracket(rng):
    a, b, t = rng.uniform(0.05, 0.09), rng.uniform(0.04, 0.07), rng.uniform(0.012, 0.02)
    poly = [(0, 0), (a, 0), (a, t), (t, t), (t, b), (0, b)]
    return extrude(poly, rng.uniform(0.015, 0.03)), rng.uniform(0.02, 0.12)


def star(rng):
    outer, inner = rng.uniform(0.03, 0.05), 0.0
    inner = outer * rng.uniform(0.4, 0.55)
    poly = []
    for k in range(10):
        r = outer if k % 2 == 0 else inner
        a = math.pi / 2 + math.pi * k / 5
        poly.append((r * math.cos(a), r * math.sin(a)))
    return extrude(poly, rng.uniform(0.015, 0.03)), rng.uniform(0.03, 0.10)


def banana(rng):
    length, r = rng.uniform(0.15, 0.20), rng.uniform(0.015, 0.02)
    bend = rng.uniform(0.6, 1.0)
    radius = length / bend
    m = 20
    path, radii = [], []
    for k in range(m):
        s = (k / (m - 1) - 0.5) * bend
        path.append((radius * math.sin(s), radius * (1 - math.cos(s)), r))
        radii.append(r * (0.45 + 0.55 * math.sin(math.pi * (0.08 + 0.84 * k / (m - 1)))))
    return tube(path, radii), rng.uniform(0.12, 0.18)


def bowl(rng):
    r, depth, wall = rng.uniform(0.05, 0.07), rng.uniform(0.035, 0.05), 0.004
    outer = [(r * math.sin(math.pi / 2 * k / 8), depth * (1 - math.cos(math.pi / 2 * k / 8))) for k in range(9)]
    inner = [((r - wall) * math.sin(math.pi / 2 * k / 8), wall + (depth - wall) * (1 - math.cos(math.pi / 2 * k / 8))) for k in range(8, -1, -1)]
    profile = [(0, 0)] + outer[1:] + inner[:-1] + [(0, wall)]
    return revolve(profile), rng.uniform(0.15, 0.35)


def cross(rng):
    a, t = rng.uniform(0.035, 0.055), rng.uniform(0.012, 0.02)
    poly = [(t, -t), (a, -t), (a, t), (t, t), (t, a), (-t, a), (-t, t), (-a, t), (-a, -t), (-t, -t), (-t, -a), (t, -a)]
    return extrude(poly, rng.uniform(0.012, 0.025)), rng.uniform(0.02, 0.10)


def wedge(rng):
    a, b = rng.uniform(0.05, 0.09), rng.uniform(0.03, 0.06)
    poly = [(0, 0), (a, 0), (0, b)]
    return extrude(poly, rng.uniform(0.03, 0.05)), rng.uniform(0.03, 0.15)


FAMILIES = [("ring", ring), ("mug", mug), ("bracket", bracket), ("star", star),
            ("banana", banana), ("bowl", bowl), ("cross", cross), ("wedge", wedge)]


def hammer(rng):
    length, t = rng.uniform(0.18, 0.25), rng.uniform(0.018, 0.026)
    head_l, head_t = rng.uniform(0.07, 0.10), rng.uniform(0.022, 0.032)
    handle = cuboid((0, 0, head_t / 2), (length, t, t))
    head = cuboid((length / 2 - head_t / 2, 0, head_t / 2), (head_t, head_l, head_t))
    return merge(handle, head), rng.uniform(0.2, 0.45)


def spatula(rng):
    length, t = rng.uniform(0.13, 0.18), rng.uniform(0.012, 0.018)
    blade_l, blade_w, blade_t = rng.uniform(0.05, 0.08), rng.uniform(0.045, 0.06), rng.uniform(0.003, 0.006)
    handle = cuboid((0, 0, t / 2), (length, t, t))
    blade = cuboid((length / 2 + blade_l / 2, 0, blade_t / 2), (blade_l, blade_w, blade_t))
    return merge(handle, blade), rng.uniform(0.04, 0.09)


def hexnut(rng):
    r, hole, h = rng.uniform(0.02, 0.03), rng.uniform(0.4, 0.6), rng.uniform(0.01, 0.02)
    outer, inner = [], []
    for k in range(24):
        a = 2 * math.pi * k / 24
        # The hexagon's boundary at angle a: its apothem over the cosine to the nearest face.
        face = math.pi / 6 - ((a + math.pi / 6) % (math.pi / 3))
        rh = r * math.cos(math.pi / 6) / math.cos(face)
        outer.append((rh * math.cos(a), rh * math.sin(a)))
        inner.append((hole * r * math.cos(a), hole * r * math.sin(a)))
    return prism_between(outer, inner, h), rng.uniform(0.03, 0.09)


def pyramid(rng):
    a, h = rng.uniform(0.035, 0.06), rng.uniform(0.03, 0.06)
    poly = [(-a / 2, -a / 2), (a / 2, -a / 2), (a / 2, a / 2), (-a / 2, a / 2)]
    return frustum(poly, h, rng.uniform(0.15, 0.5)), rng.uniform(0.04, 0.15)


def crescent(rng):
    r, t, h = rng.uniform(0.04, 0.06), rng.uniform(0.014, 0.022), rng.uniform(0.015, 0.03)
    span = rng.uniform(0.55, 0.8) * math.pi
    outer = [(r * math.cos(a), r * math.sin(a)) for a in (-span + 2 * span * k / 16 for k in range(17))]
    inner = [((r - t) * math.cos(a), (r - t) * math.sin(a)) for a in (-span + 2 * span * k / 16 for k in range(17))]
    return prism_between(outer, inner, h, closed=False), rng.uniform(0.03, 0.10)


def egg(rng):
    length, r = rng.uniform(0.05, 0.075), rng.uniform(0.02, 0.028)
    profile = [(0, 0)]
    for k in range(1, 12):
        u = k / 12
        # Wider towards the bottom: a prolate profile skewed by (1 + 0.2 cos).
        profile.append((r * math.sin(math.pi * u) * (1 + 0.15 * math.cos(math.pi * u)), length * (1 - math.cos(math.pi * u)) / 2))
    profile.append((0, length))
    return along_x(revolve(profile), -length / 2, r), rng.uniform(0.04, 0.08)


def dumbbell(rng):
    bar, br = rng.uniform(0.08, 0.13), rng.uniform(0.008, 0.012)
    dr, dt = rng.uniform(0.022, 0.032), rng.uniform(0.015, 0.025)
    handle = tube([(-bar / 2, 0, dr), (bar / 2, 0, dr)], [br, br])
    disc = revolve([(0, 0), (dr, 0), (dr, dt), (0, dt)])
    ends = [along_x(disc, x0, dr) for x0 in (-bar / 2 - dt / 2, bar / 2 - dt / 2)]
    return merge(handle, *ends), rng.uniform(0.15, 0.5)


def chevron(rng):
    a, b, t, h = rng.uniform(0.035, 0.055), rng.uniform(0.025, 0.045), rng.uniform(0.012, 0.018), rng.uniform(0.012, 0.025)
    # Counter-clockwise about the region inside the V; the inner edge runs parallel to the outer,
    # t away (the arms' thickness), meeting at `dip` above the outer vertex.
    dip = t * math.hypot(a, b) / a
    reach = a - dip * a / b
    outer = [(-a, b), (0, 0), (a, b)]
    inner = [(-reach, b), (0, dip), (reach, b)]
    return prism_between(outer, inner, h, closed=False), rng.uniform(0.02, 0.08)


def cone(rng):
    r, h = rng.uniform(0.025, 0.035), rng.uniform(0.05, 0.09)
    return revolve([(0, 0), (r, 0), (0.2 * r, h), (0, h)]), rng.uniform(0.03, 0.12)


def tee(rng):
    length, r = rng.uniform(0.08, 0.12), rng.uniform(0.009, 0.013)
    stem = rng.uniform(0.04, 0.06)
    run = tube([(-length / 2, 0, r), (length / 2, 0, r)], [r, r])
    branch = tube([(0, r * 0.5, r), (0, stem, r)], [r, r])
    return merge(run, branch), rng.uniform(0.03, 0.10)


TRAIN_FAMILIES = [("hammer", hammer), ("spatula", spatula), ("hexnut", hexnut), ("pyramid", pyramid),
                  ("crescent", crescent), ("egg", egg), ("dumbbell", dumbbell), ("chevron", chevron),
                  ("cone", cone), ("tee", tee)]


# The second training set's families (`--set train2`): ten more shapes, none of the objects
# split's eight nor the first training set's ten, and none a near copy of a held-out one (no
# rings, cups, bowls, L, U or Z profiles, stars, crosses, triangular prisms or curved tubes), so
# that the objects split still measures families never trained on. They add what the first set
# lacks most: variety of outline and height in piles (issue 28: networks score the training
# families' piles as well as the procedural ones', and the held-out families' piles 20-30 points
# lower). Unlike the sets above, each object is written as its convex parts (one OBJ `o` each,
# so the importer takes them as they are instead of decomposing the whole: a fork's 3 mm tines
# would not survive VHACD's voxels), with outward faces throughout, and its mass is its volume
# times a density of its material.


def parts(*meshes):
    """Meshes kept apart: (verts, faces, face ranges), one range per part, for `write`."""
    ends = list(itertools.accumulate(len(f) for _, f in meshes))
    return (*merge(*meshes), list(zip([0] + ends[:-1], ends)))


def volume(mesh):
    """Signed volume of a closed mesh (divergence theorem); parts that touch are counted once each."""
    verts, faces = mesh[0], mesh[1]
    total = 0.0
    for a, b, c in faces:
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = verts[a], verts[b], verts[c]
        total += (ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)) / 6
    return total


def of_density(mesh, rng, lo, hi):
    """The mesh and its mass (kg) at a density drawn from [lo, hi] g/cm3."""
    return mesh, volume(mesh) * 1e6 * rng.uniform(lo, hi) / 1000


def screwdriver(rng):
    handle_l, handle_r = rng.uniform(0.07, 0.10), rng.uniform(0.011, 0.016)
    shaft_l, shaft_r = rng.uniform(0.06, 0.10), rng.uniform(0.0025, 0.004)
    handle = tube([(0, 0, handle_r), (handle_l, 0, handle_r)], [handle_r, handle_r * 0.85], outward=True)
    shaft = tube([(handle_l, 0, handle_r), (handle_l + shaft_l, 0, handle_r)], [shaft_r, shaft_r], outward=True)
    return of_density(parts(handle, shaft), rng, 1.1, 1.5)  # a plastic handle, a steel shaft


def dogbone(rng):
    # A flat bar with round ends (a flat dog-bone), from the ends' discs to the bar between them.
    length, w, t = rng.uniform(0.12, 0.18), rng.uniform(0.012, 0.018), rng.uniform(0.004, 0.007)
    er = rng.uniform(0.014, 0.02)
    bar = cuboid((0, 0, t / 2), (length - 2 * er, w, t))
    ends = [[(x + er * math.cos(a), er * math.sin(a)) for a in (2 * math.pi * k / 20 for k in range(20))]
            for x in (-length / 2 + er, length / 2 - er)]
    return of_density(parts(bar, *(extrude(e, t) for e in ends)), rng, 1.2, 2.7)  # plastic to aluminium


def bottle(rng):
    r, h = rng.uniform(0.022, 0.035), rng.uniform(0.10, 0.16)
    neck_r, neck_h = r * rng.uniform(0.3, 0.45), h * rng.uniform(0.15, 0.25)
    body = h - neck_h
    # Body and neck as two convex parts (the radius falls to the shoulder, then holds at the neck,
    # which one revolved part would not be).
    low = revolve([(0, 0), (r, 0), (r, body * 0.8), (r * 0.75, body * 0.92), (neck_r, body), (0, body)])
    neck = revolve([(0, body), (neck_r, body), (neck_r, h), (0, h)])
    return of_density(parts(low, neck), rng, 0.3, 0.9)  # a plastic bottle, part filled


def fork(rng):
    length, w, t = rng.uniform(0.10, 0.14), rng.uniform(0.008, 0.012), rng.uniform(0.003, 0.005)
    head_l, head_w = rng.uniform(0.03, 0.045), rng.uniform(0.022, 0.03)
    tines = rng.choice([3, 4])
    pieces = [cuboid((0, 0, t / 2), (length, w, t)),
              cuboid((length / 2 + 0.005, 0, t / 2), (0.01, head_w, t))]
    tw = head_w / (2 * tines - 1)
    for k in range(tines):
        y = -head_w / 2 + tw / 2 + 2 * tw * k
        pieces.append(cuboid((length / 2 + 0.01 + head_l / 2, y, t / 2), (head_l, tw, t)))
    return of_density(parts(*pieces), rng, 7.8, 8.0)  # stainless steel


def hbeam(rng):
    length, a, b, t = rng.uniform(0.06, 0.11), rng.uniform(0.03, 0.045), rng.uniform(0.03, 0.045), rng.uniform(0.005, 0.009)
    # An H section along x: two flanges (y = +-a/2, height b) and the web between them.
    flanges = [cuboid((0, y, b / 2), (length, t, b)) for y in (-a / 2 + t / 2, a / 2 - t / 2)]
    web = cuboid((0, 0, b / 2), (length, a - 2 * t, t))
    return of_density(parts(*flanges, web), rng, 2.6, 2.8)  # an aluminium extrusion


def capsule(rng):
    length, r = rng.uniform(0.04, 0.08), rng.uniform(0.008, 0.016)
    profile = [(0, 0)]
    profile += [(r * math.sin(math.pi / 2 * k / 6), r * (1 - math.cos(math.pi / 2 * k / 6))) for k in range(1, 7)]
    profile += [(r * math.cos(math.pi / 2 * k / 6), length - r + r * math.sin(math.pi / 2 * k / 6)) for k in range(0, 6)]
    profile.append((0, length))
    return of_density(along_x(revolve(profile), -length / 2, r), rng, 1.0, 1.2)


def puck(rng):
    # Narrower than the gripper's stroke, lying flat: a hockey puck to a draughts piece.
    r, h = rng.uniform(0.015, 0.035), rng.uniform(0.008, 0.025)
    return of_density(revolve([(0, 0), (r, 0), (r, h), (0, h)]), rng, 1.1, 1.5)  # rubber or plastic


def carton(rng):
    size = (rng.uniform(0.04, 0.10), rng.uniform(0.03, 0.07), rng.uniform(0.02, 0.06))
    return of_density(cuboid((0, 0, size[2] / 2), size), rng, 0.2, 0.7)  # a packed carton


def knob(rng):
    r1, h1 = rng.uniform(0.02, 0.035), rng.uniform(0.01, 0.02)
    r2, h2 = r1 * rng.uniform(0.35, 0.6), rng.uniform(0.015, 0.03)
    base = revolve([(0, 0), (r1, 0), (r1, h1), (0, h1)])
    stem = revolve([(0, h1), (r2, h1), (r2, h1 + h2), (0, h1 + h2)])
    return of_density(parts(base, stem), rng, 1.1, 1.4)


def pencil(rng):
    # A hexagonal rod with a conical tip, lying along x.
    length, r = rng.uniform(0.10, 0.18), rng.uniform(0.004, 0.006)
    tip = rng.uniform(0.015, 0.025)
    hexagon = [(r * math.cos(math.pi / 3 * k), r * math.sin(math.pi / 3 * k)) for k in range(6)]
    rod = along_x(extrude(hexagon, length - tip), -length / 2, r)
    cone_ = along_x(revolve([(0, 0), (r * math.cos(math.pi / 6), 0), (0, tip)]), length / 2 - tip, r)
    return of_density(parts(rod, cone_), rng, 0.6, 0.8)  # wood


TRAIN2_FAMILIES = [("screwdriver", screwdriver), ("dogbone", dogbone), ("bottle", bottle), ("fork", fork),
                   ("hbeam", hbeam), ("capsule", capsule), ("puck", puck), ("carton", carton),
                   ("knob", knob), ("pencil", pencil)]

def write(out, name, mesh, mass, color):
    verts, faces = mesh[0], mesh[1]
    lines = [f"# {name}: written by scripts/make-objects.py"]
    lines += [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in verts]
    if len(mesh) == 3:  # parts: an OBJ object each, which the importer takes as its pieces
        for k, (lo, hi) in enumerate(mesh[2]):
            lines.append(f"o part{k}")
            lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces[lo:hi]]
    else:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    (out / f"{name}.obj").write_text("\n".join(lines) + "\n")
    r, g, b = color
    (out / f"{name}.urdf").write_text(f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="base">
    <contact><lateral_friction value="0.5"/></contact>
    <inertial><mass value="{mass:.3f}"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><mesh filename="{name}.obj" scale="1 1 1"/></geometry>
      <material name="c"><color rgba="{r:.2f} {g:.2f} {b:.2f} 1"/></material></visual>
    <collision><geometry><mesh filename="{name}.obj" scale="1 1 1"/></geometry></collision>
  </link>
</robot>
""")


SETS = {
    # name: (families, objects per family, seed, default folder)
    "objects": (FAMILIES, 4, 20261216, "assets/objects"),
    "train": (TRAIN_FAMILIES, 6, 20261224, "assets/objects-train"),
    "train2": (TRAIN2_FAMILIES, 6, 20261225, "assets/objects-train2"),
}


def main(which, out):
    families, per, seed, default = SETS[which]
    out = Path(out or default)
    out.mkdir(parents=True, exist_ok=True)
    rng = random.Random(seed)
    for family, make in families:
        for k in range(per):
            mesh, mass = make(rng)
            color = (rng.uniform(0.1, 0.9), rng.uniform(0.1, 0.9), rng.uniform(0.1, 0.9))
            write(out, f"{family}-{k}", mesh, mass, color)
    print(f"{len(families) * per} objects -> {out}")


if __name__ == "__main__":
    args = sys.argv[1:]
    which = "objects"
    if args[:1] == ["--set"]:
        if len(args) < 2 or args[1] not in SETS:
            sys.exit(f"make-objects.py: --set: one of {', '.join(SETS)}")
        which, args = args[1], args[2:]
    main(which, args[0] if args else None)
