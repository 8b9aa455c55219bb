#!/usr/bin/env python3
"""Writes the visual database's textures (docs/visual.md): grass.png and asphalt.png, 128 x 128
8-bit sRGB, seamlessly tiling value noise (pure Python, no imaging library). The renderer divides
each texture by its mean colour, so only the pattern matters; the colours come from the
manifest. Run from anywhere: python3 config/visual/textures/make_textures.py"""
import os, random, struct, zlib

N = 128
HERE = os.path.dirname(os.path.abspath(__file__))


def png(path, rows):
    raw = b"".join(b"\x00" + bytes(r) for r in rows)
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    ihdr = struct.pack(">IIBBBBB", N, N, 8, 2, 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 9))
                + chunk(b"IEND", b""))


def noise(period, seed):
    """Value noise with `period` lattice cells across the tile (wraps around)."""
    rnd = random.Random(seed)
    lat = [[rnd.random() for _ in range(period)] for _ in range(period)]
    def f(x, y):  # x, y in [0, 1)
        gx, gy = x * period, y * period
        i, j = int(gx), int(gy)
        u, v = gx - i, gy - j
        u, v = u * u * (3 - 2 * u), v * v * (3 - 2 * v)
        a = lat[j % period][i % period]; b = lat[j % period][(i + 1) % period]
        c = lat[(j + 1) % period][i % period]; d = lat[(j + 1) % period][(i + 1) % period]
        return (a + (b - a) * u) * (1 - v) + (c + (d - c) * u) * v
    return f


def clamp(x):
    return max(0, min(255, int(round(x))))


def grass():
    o = [noise(4, 1), noise(16, 2), noise(64, 3)]
    blade = random.Random(4)
    rows = []
    for y in range(N):
        r = []
        for x in range(N):
            g = 0.45 * o[0](x / N, y / N) + 0.35 * o[1](x / N, y / N) + 0.2 * o[2](x / N, y / N)
            k = 0.55 + 0.9 * g + 0.25 * (blade.random() - 0.5)
            r += [clamp(95 * k), clamp(140 * k), clamp(60 * k * (0.8 + 0.4 * o[0](y / N, x / N)))]
        rows.append(r)
    return rows


def asphalt():
    o = [noise(8, 5), noise(32, 6)]
    grain = random.Random(7)
    rows = []
    for y in range(N):
        r = []
        for x in range(N):
            g = 0.6 * o[0](x / N, y / N) + 0.4 * o[1](x / N, y / N)
            k = 0.8 + 0.35 * g + 0.35 * (grain.random() - 0.5)
            if grain.random() < 0.02:
                k += 0.35  # a light stone in the aggregate
            r += [clamp(120 * k)] * 2 + [clamp(124 * k)]
        rows.append(r)
    return rows


png(os.path.join(HERE, "grass.png"), grass())
png(os.path.join(HERE, "asphalt.png"), asphalt())
