"""`render_mode="rgb_array"`: a small software drawing, with numpy, of what flightschool's replay
viewer shows of a world. The 2D worlds are drawn as the side view they are (ground, platform,
targets, the vehicle at its tilt, its thrusters' flames); the 3D worlds as a top view (x, y)
beside a side view (x, z): bounds, obstacles, goals or the current target, and the vehicle's
arms and rotors at its attitude, drawn `draw_scale` times larger as the replay draws them.
Everything comes from the world itself (its replay scene, the episode's geometry and each
step's view), nothing is guessed from the observation."""

from __future__ import annotations

import json

import numpy as np

#: Image height, pixels (2D worlds: one panel; 3D worlds: two square panels side by side).
HEIGHT = 240

WHITE = (255, 255, 255)
GRID = (232, 236, 246)
BOUNDS = (153, 153, 153)
OUT = (221, 136, 136)
SOIL = (184, 154, 106)
GRASS = (106, 154, 74)
PAD = (85, 85, 102)
PAD_TOP = (255, 204, 0)
BODY = (51, 68, 85)
WINDOW = (136, 204, 255)
FLAME = (255, 120, 0)
TARGET = (40, 170, 60)
TARGET_NOW = (224, 160, 0)
DONE = (170, 170, 170)
OBSTACLE = (138, 143, 153)
NOSE = (214, 39, 40)
ROTOR = (120, 120, 120)


class _Panel:
    """A pixel area of an image onto a world rectangle `(u0, v0)`–`(u1, v1)` (v up), at one
    scale on both axes, centred."""

    def __init__(self, img: np.ndarray, box: tuple[float, float, float, float], pad: int = 8):
        self.img = img
        h, w = img.shape[:2]
        u0, v0, u1, v1 = box
        self.k = min((w - 2 * pad) / (u1 - u0), (h - 2 * pad) / (v1 - v0))
        self.ou = (w - self.k * (u1 - u0)) / 2 - self.k * u0
        self.ov = (h + self.k * (v1 - v0)) / 2 + self.k * v0
        self.box = box

    def px(self, u, v):
        """Pixel coordinates (column, row), floats, of world points."""
        return self.ou + self.k * np.asarray(u, float), self.ov - self.k * np.asarray(v, float)

    def _grid(self, c0, c1, r0, r1):
        """The pixel centres of the clipped pixel box (columns as a row, rows as a column, to
        broadcast), and the image slice they fill."""
        h, w = self.img.shape[:2]
        c0, r0 = max(int(np.floor(c0)), 0), max(int(np.floor(r0)), 0)
        c1, r1 = min(int(np.ceil(c1)) + 1, w), min(int(np.ceil(r1)) + 1, h)
        if c0 >= c1 or r0 >= r1:
            return None
        cols = np.arange(c0, c1)[None, :] + 0.5
        rows = np.arange(r0, r1)[:, None] + 0.5
        return cols, rows, self.img[r0:r1, c0:c1]

    def rect(self, u0, v0, u1, v1, colour, min_px: float = 1.0):
        """Fills the axis-aligned world rectangle (at least `min_px` pixels on each side)."""
        (a, b), (c, d) = self.px([u0, u1], [v0, v1])
        lo_c, hi_c = min(a, b), max(a, b)
        lo_r, hi_r = min(c, d), max(c, d)
        if hi_c - lo_c < min_px:
            lo_c, hi_c = (lo_c + hi_c - min_px) / 2, (lo_c + hi_c + min_px) / 2
        if hi_r - lo_r < min_px:
            lo_r, hi_r = (lo_r + hi_r - min_px) / 2, (lo_r + hi_r + min_px) / 2
        g = self._grid(lo_c, hi_c, lo_r, hi_r)
        if g is not None:
            cols, rows, out = g
            out[(cols >= lo_c) & (cols <= hi_c) & (rows >= lo_r) & (rows <= hi_r)] = colour

    def polygon(self, points, colour):
        """Fills the convex world polygon `points` (`k × 2`, either winding)."""
        c, r = self.px(*np.asarray(points, float).T)
        g = self._grid(c.min(), c.max(), r.min(), r.max())
        if g is None:
            return
        cols, rows, out = g
        sides = []
        for i in range(len(c)):
            j = (i + 1) % len(c)
            sides.append((c[j] - c[i]) * (rows - r[i]) - (r[j] - r[i]) * (cols - c[i]))
        sides = np.stack(np.broadcast_arrays(*sides))
        out[(sides >= 0).all(0) | (sides <= 0).all(0)] = colour

    def disc(self, u, v, radius, colour, ring_px: float | None = None, min_px: float = 1.5):
        """Fills a world disc (or only its rim, `ring_px` wide)."""
        c, r = self.px(u, v)
        rad = max(radius * self.k, min_px)
        g = self._grid(c - rad, c + rad, r - rad, r + rad)
        if g is not None:
            cols, rows, out = g
            d = np.hypot(cols - c, rows - r)
            inside = d <= rad
            if ring_px is not None:
                inside &= d >= rad - ring_px
            out[inside] = colour

    def line(self, p, q, colour, width_px: float = 2.0):
        """A segment between world points `p` and `q`, `width_px` pixels wide."""
        (c0, c1), (r0, r1) = self.px([p[0], q[0]], [p[1], q[1]])
        h = width_px / 2
        g = self._grid(min(c0, c1) - h, max(c0, c1) + h, min(r0, r1) - h, max(r0, r1) + h)
        if g is None:
            return
        cols, rows, out = g
        dc, dr = c1 - c0, r1 - r0
        t = ((cols - c0) * dc + (rows - r0) * dr) / max(dc * dc + dr * dr, 1e-12)
        t = np.minimum(np.maximum(t, 0.0), 1.0)
        out[np.hypot(cols - c0 - t * dc, rows - r0 - t * dr) <= h] = colour

    def outline(self, u0, v0, u1, v1, colour):
        """The rim of an axis-aligned world rectangle, one pixel wide."""
        for p, q in (((u0, v0), (u1, v0)), ((u1, v0), (u1, v1)),
                     ((u1, v1), (u0, v1)), ((u0, v1), (u0, v0))):
            self.line(p, q, colour, 1.0)

    def grid(self, colour=GRID):
        """Lines every metre across the panel's world rectangle."""
        u0, v0, u1, v1 = self.box
        for u in range(int(np.ceil(u0)), int(np.floor(u1)) + 1):
            self.line((u, v0), (u, v1), colour, 1.0)
        for v in range(int(np.ceil(v0)), int(np.floor(v1)) + 1):
            self.line((u0, v), (u1, v), colour, 1.0)


def _rotate(quat, points) -> np.ndarray:
    """Body points (`k × 3`) turned by the quaternion `(x, y, z, w)` into the world frame."""
    x, y, z, w = quat
    m = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    return np.asarray(points, float) @ m.T


class Renderer:
    """Draws one world's views: `Renderer(scene_json, control_dt)`, then `frame(view)` for the
    dict a `view()` of the Rust side returns, an `(H, W, 3)` `uint8` image."""

    def __init__(self, scene: str, control_dt: float):
        self.scene = json.loads(scene)
        #: Frames per second of a video of every control step.
        self.fps = round(1.0 / control_dt, 3)
        self.dim = self.scene["dim"]
        self.width = int(HEIGHT * 4 / 3) if self.dim == 2 else 2 * HEIGHT
        self._background: tuple[str, np.ndarray, dict] | None = None

    def frame(self, view: dict) -> np.ndarray:
        """The image of one view (`pos`, `angle`, `quat`, `act`, `target`, `geometry`)."""
        if self._background is None or self._background[0] != view["geometry"]:
            geometry = json.loads(view["geometry"])
            img = np.empty((HEIGHT, self.width, 3), np.uint8)
            img[:] = WHITE
            self._draw_background(img, geometry)
            self._background = (view["geometry"], img, geometry)
        _, img, geometry = self._background
        img = img.copy()
        if self.dim == 2:
            self._draw_2d(img, geometry, view)
        else:
            self._draw_3d(img, geometry, view)
        return img

    # ---- 2D: a side view to scale ----

    def _panel_2d(self, img) -> _Panel:
        sc = self.scene
        if sc["vehicle"] == "lander":
            m = sc["margin"]
            return _Panel(img, (-m, 0.0, sc["width"] + m, sc["height"] + m))
        return _Panel(img, (-0.3, -0.3, sc["width"] + 0.3, sc["height"] + 0.3))

    def _draw_background(self, img, geometry):
        if self.dim == 3:
            for panel, (a, b) in zip(self._panels_3d(img), ((0, 1), (0, 2))):
                self._static_3d(panel, a, b, geometry)
            img[:, HEIGHT - 1:HEIGHT + 1] = BOUNDS
            return
        sc, p = self.scene, self._panel_2d(img)
        p.grid()
        p.outline(0, 0, sc["width"], sc["height"], BOUNDS)
        if sc["vehicle"] == "lander":
            m = sc["margin"]
            p.outline(-m, 0, sc["width"] + m, sc["height"] + m, OUT)
            u0, _, u1, _ = p.box
            p.rect(u0, 0, u1, sc["ground"], SOIL)
            p.rect(u0, sc["ground"] - 0.03, u1, sc["ground"], GRASS)
            (x, y), (hx, hy) = geometry["platform"], sc["platform_half"]
            p.line((x, y - hy), (x, sc["ground"]), PAD, 2.0)
            p.rect(x - hx, y - hy, x + hx, y + hy, PAD)
            p.rect(x - hx, y + hy - 0.03, x + hx, y + hy, PAD_TOP)

    def _draw_2d(self, img, geometry, view):
        sc, p = self.scene, self._panel_2d(img)
        if sc["vehicle"] != "lander":
            targets = geometry["targets"]
            now = view["target"]
            current = min(range(len(targets)),
                          key=lambda i: np.hypot(targets[i][0] - now[0], targets[i][1] - now[1]))
            for i, (tx, ty) in enumerate(targets):
                colour = DONE if i < current else TARGET
                p.disc(tx, ty, sc["reach_radius"], colour, ring_px=None if i == current else 2)
        x, y, _ = view["pos"]
        ang, act = view["angle"], view["act"]
        c, s = np.cos(ang), np.sin(ang)

        def body(points):
            pts = np.asarray(points, float)
            u, v = pts[:, 0], pts[:, 1]
            return np.stack([x + c * u - s * v, y + s * u + c * v], 1)

        def flame(u, v, length, half):
            if length > 1e-3:
                p.polygon(body([(u - half, v), (u + half, v), (u, v - length)]), FLAME)

        bx, by = sc["body_half"]
        if sc["vehicle"] == "lander":
            flame(0, -by, 0.45 * act[0], 0.07)
            flame(-bx + 0.04, -by, 0.22 * act[1], 0.035)
            flame(bx - 0.04, -by, 0.22 * act[2], 0.035)
            p.polygon(body([(-bx, -by), (bx, -by), (bx, by), (-bx, by)]), BODY)
            p.polygon(body([(-0.35 * bx, 0), (0.35 * bx, 0), (0.35 * bx, 0.8 * by),
                            (-0.35 * bx, 0.8 * by)]), WINDOW)
        else:
            arm = sc["arm"]
            p.polygon(body([(-arm, -by), (arm, -by), (arm, by), (-arm, by)]), BODY)
            for u, a in ((-arm, act[0]), (arm, act[1])):
                if a > 1e-3:  # thrust pushes the body up: the jet goes down from the rotor
                    flame(u, -by, 0.6 * a, 0.04)
                p.polygon(body([(u - 0.12, by), (u + 0.12, by), (u + 0.12, by + 0.04),
                                (u - 0.12, by + 0.04)]), ROTOR)

    # ---- 3D: top view (x, y) and side view (x, z) ----

    def _panels_3d(self, img) -> list[_Panel]:
        lo, hi = np.asarray(self.scene["bounds_min"]), np.asarray(self.scene["bounds_max"])
        m = 0.05 * (hi - lo).max()
        top = _Panel(img[:, :HEIGHT], (lo[0] - m, lo[1] - m, hi[0] + m, hi[1] + m))
        side = _Panel(img[:, HEIGHT:], (lo[0] - m, min(lo[2], 0) - m, hi[0] + m, hi[2] + m))
        return [top, side]

    def _static_3d(self, p: _Panel, a: int, b: int, geometry):
        sc = self.scene
        lo, hi = sc["bounds_min"], sc["bounds_max"]
        if b == 2:  # the side view: the ground
            u0, v0, u1, _ = p.box
            p.rect(u0, v0, u1, 0.0, (201, 211, 189))
        p.grid()
        p.outline(lo[a], lo[b], hi[a], hi[b], OUT)
        if "target_min" in sc:
            t0, t1 = sc["target_min"], sc["target_max"]
            p.outline(t0[a], t0[b], t1[a], t1[b], (153, 187, 153))
        for o in sc.get("obstacles", []):
            cen, shape = o["centre"], o["shape"]
            if shape == "box":
                h = o["half_extents"]
                p.rect(cen[a] - h[a], cen[b] - h[b], cen[a] + h[a], cen[b] + h[b], OBSTACLE)
            elif shape == "sphere" or b != 2:  # a ball, or an upright cylinder seen from above
                p.disc(cen[a], cen[b], o["radius"], OBSTACLE)
            else:  # an upright cylinder (or capsule) from the side
                r, hh = o["radius"], o["half_height"] + (o["radius"] if shape == "capsule" else 0)
                p.rect(cen[a] - r, cen[b] - hh, cen[a] + r, cen[b] + hh, OBSTACLE)
        goals = geometry.get("goals", [])
        for g in goals:
            p.disc(g[a], g[b], sc.get("goal_radius", 0.2), TARGET, ring_px=2)

    def _draw_3d(self, img, geometry, view):
        sc = self.scene
        pos, quat, act = np.asarray(view["pos"]), view["quat"], view["act"]
        radius = sc.get("goal_radius", sc.get("target_radius", 0.2))
        s = sc.get("draw_scale", 1.0)
        if sc["vehicle"] == "quadrotor":
            arm, d = sc["arm"] * s, sc["arm"] * s / np.sqrt(2)
            rotors = _rotate(quat, [(d, d, 0), (d, -d, 0), (-d, -d, 0), (-d, d, 0)]) + pos
            nose = _rotate(quat, [(0.6 * arm, 0, 0)])[0] + pos
            up = _rotate(quat, [(0, 0, 0.8 * arm)])[0] + pos
            edges = [(pos, r) for r in rotors]
            rotor_r = 0.45 * arm
        else:
            hx, hy, hz = np.asarray(sc["body_half"]) * s
            corners = np.array([(i * hx, j * hy, k * hz) for i in (-1, 1) for j in (-1, 1)
                                for k in (-1, 1)])
            world = _rotate(quat, corners) + pos
            edges = [(world[i], world[j]) for i in range(8) for j in range(i + 1, 8)
                     if bin(i ^ j).count("1") == 1]
            off = sc["rotor_offset"] * s
            rotors = _rotate(quat, [(0, off, hz), (0, -off, hz)]) + pos
            nose = _rotate(quat, [(hx + 0.3 * s, 0, 0)])[0] + pos
            up = _rotate(quat, [(0, 0, hz + 0.6 * s * 0.3)])[0] + pos
            rotor_r = 0.07 * s
        for p, (a, b) in zip(self._panels_3d(img), ((0, 1), (0, 2))):
            if view["target"] is not None:
                t = view["target"]
                p.disc(t[a], t[b], radius, TARGET_NOW, ring_px=3)
            if b == 2:  # the drop line to the ground
                p.line((pos[0], 0.0), (pos[0], pos[2]), GRID, 1.0)
            for q, r in edges:
                p.line((q[a], q[b]), (r[a], r[b]), BODY, 2.0)
            for i, r in enumerate(rotors):
                level = float(np.clip((act[i] + 1) / 2, 0, 1)) if i < len(act) else 0.0
                colour = tuple(int(ROTOR[c] + level * (FLAME[c] - ROTOR[c])) for c in range(3))
                p.disc(r[a], r[b], rotor_r, colour, ring_px=2)
            p.line((pos[a], pos[b]), (up[a], up[b]), WINDOW, 2.0)
            p.line((pos[a], pos[b]), (nose[a], nose[b]), NOSE, 2.0)
