//! Obstacle layouts of `delivery3d`, drawn per episode from its seed: the destination pad, the
//! obstacles between the pads, and the guarantee that a path with the configured clearance joins
//! the two cruise points (a breadth-first search over a grid of the free space).

use crate::config::{Delivery3dConfig, Obstacle, LAYOUT_DRAWS};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::Vector;
use std::collections::VecDeque;

/// One episode's layout: where the pads are and what stands between them.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Centre of the start pad, on the ground (always the origin).
    pub start: Vector,
    /// Centre of the destination pad, on the ground.
    pub pad: Vector,
    /// The obstacles: the drawn ones, then the config's fixed ones.
    pub obstacles: Vec<Obstacle>,
}

/// Why no layout could be drawn.
#[derive(Debug, Clone, PartialEq)]
pub enum LayoutError {
    /// No draw of [`LAYOUT_DRAWS`] left a clear path.
    NoClearPath,
}

/// Side of the grid cells of the path search, m.
const CELL: f32 = 0.2;
/// Highest point of the path search (and of the bounds), m.
pub const CEILING: f32 = 3.0;

/// Signed distance from `p` to the surface of `o` (negative inside).
pub fn distance_to(o: &Obstacle, p: Vector) -> f32 {
    match *o {
        Obstacle::Sphere { centre, radius } => (p - Vector::from_array(centre)).length() - radius,
        Obstacle::Box {
            centre,
            half_extents,
        } => {
            let q = (p - Vector::from_array(centre)).abs() - Vector::from_array(half_extents);
            q.max(Vector::ZERO).length() + q.max_element().min(0.0)
        }
        Obstacle::Cylinder {
            centre,
            radius,
            half_height,
        } => {
            let c = Vector::from_array(centre);
            let dxy = (p.x - c.x).hypot(p.y - c.y) - radius;
            let dz = (p.z - c.z).abs() - half_height;
            dxy.max(dz).min(0.0) + dxy.max(0.0).hypot(dz.max(0.0))
        }
        Obstacle::Capsule {
            centre,
            radius,
            half_height,
        } => {
            let c = Vector::from_array(centre);
            let z = p.z.clamp(c.z - half_height, c.z + half_height);
            (p - Vector::new(c.x, c.y, z)).length() - radius
        }
    }
}

/// Distance from `p` to the nearest of `obstacles` (+∞ without any).
pub fn nearest(obstacles: &[Obstacle], p: Vector) -> f32 {
    obstacles
        .iter()
        .map(|o| distance_to(o, p))
        .fold(f32::INFINITY, f32::min)
}

/// The horizontal distance from the vertical line through `pad` to the nearest obstacle below
/// `top` (how clear the pad's column is).
fn column_clearance(obstacles: &[Obstacle], pad: Vector, top: f32) -> f32 {
    (0..=(top / CELL) as usize)
        .map(|k| nearest(obstacles, Vector::new(pad.x, pad.y, k as f32 * CELL)))
        .fold(f32::INFINITY, f32::min)
}

/// Checks the fixed obstacles of `cfg` against the start pad (the destination pad is drawn per
/// episode, away from them): a message naming the first obstacle that sits on it.
pub fn check_fixed(cfg: &Delivery3dConfig) -> Result<(), String> {
    let top = cfg.cruise_height;
    for (i, o) in cfg.obstacles.iter().enumerate() {
        let d = column_clearance(std::slice::from_ref(o), Vector::ZERO, top);
        if d < cfg.pad_clearance {
            return Err(format!(
                "obstacle {i} (centre {:?}) comes within {d:.2} m of the start pad at the \
                 origin; expected at least delivery3d.pad_clearance = {} m",
                o.centre(),
                cfg.pad_clearance
            ));
        }
    }
    Ok(())
}

/// The checks of a `delivery3d` config that draw layouts: its fixed obstacles clear of the start
/// pad, and a layout with a clear path within [`LAYOUT_DRAWS`] draws (from seed 0). The error
/// names the key and what was expected.
pub fn check_config(cfg: &Delivery3dConfig) -> Result<(), (&'static str, String)> {
    check_fixed(cfg).map_err(|e| ("delivery3d.obstacles", e))?;
    let mut rng = <ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    draw(cfg, &mut rng).map(|_| ()).map_err(|_| {
        (
            "delivery3d.obstacle_count",
            format!(
                "no layout with a clear path of {} m between the pads in {LAYOUT_DRAWS} draws; \
                 expected fewer or smaller obstacles, a wider corridor or a smaller \
                 delivery3d.path_clearance",
                cfg.path_clearance
            ),
        )
    })
}

/// One obstacle drawn from `rng` around the point `at` (ground level): a box, a ball, a pillar
/// or a capsule of a size in `cfg.obstacle_size`.
fn draw_obstacle(cfg: &Delivery3dConfig, rng: &mut ChaCha8Rng, at: Vector) -> Obstacle {
    let [s0, s1] = cfg.obstacle_size;
    let size = if s1 > s0 {
        rng.random_range(s0..=s1)
    } else {
        s0
    };
    let height: f32 = rng.random_range(0.8..=2.6);
    match rng.random_range(0..4) {
        0 => Obstacle::Box {
            centre: [at.x, at.y, 0.5 * height],
            half_extents: [size, size * rng.random_range(0.5..=1.5), 0.5 * height],
        },
        1 => Obstacle::Sphere {
            centre: [at.x, at.y, rng.random_range(0.5..=1.8)],
            radius: size,
        },
        2 => Obstacle::Cylinder {
            centre: [at.x, at.y, 0.5 * height],
            radius: size,
            half_height: 0.5 * height,
        },
        _ => Obstacle::Capsule {
            centre: [at.x, at.y, 0.5 * height],
            radius: size,
            half_height: (0.5 * height - size).max(0.05),
        },
    }
}

/// Draws one layout from `rng`: the pad `pad_distance` away at a random bearing, then
/// `obstacle_count` obstacles along the way within `corridor` of the line, none within
/// `pad_clearance` of a pad; redrawn (up to [`LAYOUT_DRAWS`] times) until a path keeping
/// `path_clearance` from every obstacle joins the cruise points above the pads.
pub fn draw(cfg: &Delivery3dConfig, rng: &mut ChaCha8Rng) -> Result<Layout, LayoutError> {
    for _ in 0..LAYOUT_DRAWS {
        let [d0, d1] = cfg.pad_distance;
        let distance = if d1 > d0 {
            rng.random_range(d0..=d1)
        } else {
            d0
        };
        let bearing: f32 = rng.random_range(0.0..std::f32::consts::TAU);
        let dir = Vector::new(bearing.cos(), bearing.sin(), 0.0);
        let side = Vector::new(-dir.y, dir.x, 0.0);
        let pad = dir * distance;
        let [n0, n1] = cfg.obstacle_count;
        let n = if n1 > n0 {
            rng.random_range(n0..=n1)
        } else {
            n0
        };
        let mut obstacles = Vec::with_capacity(n + cfg.obstacles.len());
        let mut tries = 0;
        while obstacles.len() < n && tries < 50 * (n + 1) {
            tries += 1;
            let along = rng.random_range(0.0..=distance);
            let across = if cfg.corridor > 0.0 {
                rng.random_range(-cfg.corridor..=cfg.corridor)
            } else {
                0.0
            };
            let o = draw_obstacle(cfg, rng, dir * along + side * across);
            let one = std::slice::from_ref(&o);
            let top = cfg.cruise_height + cfg.path_clearance;
            if column_clearance(one, Vector::ZERO, top) >= cfg.pad_clearance
                && column_clearance(one, pad, top) >= cfg.pad_clearance
            {
                obstacles.push(o);
            }
        }
        if obstacles.len() < n {
            continue;
        }
        obstacles.extend(cfg.obstacles.iter().cloned());
        if column_clearance(&obstacles, pad, cfg.cruise_height) < cfg.pad_clearance {
            continue;
        }
        let up = Vector::new(0.0, 0.0, cfg.cruise_height);
        if clear_path(&obstacles, up, pad + up, cfg.path_clearance) {
            return Ok(Layout {
                start: Vector::ZERO,
                pad,
                obstacles,
            });
        }
    }
    Err(LayoutError::NoClearPath)
}

/// Whether a path from `from` to `to` keeps `clearance` from every obstacle: a breadth-first
/// search over 0.2 m cells (face neighbours, free where the cell's centre keeps `clearance`)
/// between the ground and [`CEILING`], within 1 m of the box spanned by the two points; a
/// straight line that keeps it (checked every 5 cm) needs no search.
pub fn clear_path(obstacles: &[Obstacle], from: Vector, to: Vector, clearance: f32) -> bool {
    let samples = ((to - from).length() / 0.05).ceil().max(1.0) as usize;
    if (0..=samples)
        .all(|k| nearest(obstacles, from.lerp(to, k as f32 / samples as f32)) >= clearance)
    {
        return true;
    }
    let lo = from.min(to) - Vector::new(1.0, 1.0, 0.0);
    let hi = from.max(to) + Vector::new(1.0, 1.0, 0.0);
    let (lo, hi) = (
        Vector::new(lo.x, lo.y, CELL),
        Vector::new(hi.x, hi.y, CEILING),
    );
    let dims = ((hi - lo) / CELL).ceil();
    let (nx, ny, nz) = (
        dims.x as usize + 1,
        dims.y as usize + 1,
        dims.z as usize + 1,
    );
    let cell_of = |p: Vector| -> [usize; 3] {
        let c = ((p - lo) / CELL).round().max(Vector::ZERO);
        [
            (c.x as usize).min(nx - 1),
            (c.y as usize).min(ny - 1),
            (c.z as usize).min(nz - 1),
        ]
    };
    let centre = |[x, y, z]: [usize; 3]| lo + Vector::new(x as f32, y as f32, z as f32) * CELL;
    let index = |[x, y, z]: [usize; 3]| (z * ny + y) * nx + x;
    // Cells near an obstacle only need their distance once; a cell is free when its centre
    // keeps the clearance.
    let free = |c: [usize; 3]| nearest(obstacles, centre(c)) >= clearance;
    let (start, goal) = (cell_of(from), cell_of(to));
    if !free(start) || !free(goal) {
        return false;
    }
    let mut seen = vec![false; nx * ny * nz];
    let mut queue = VecDeque::from([start]);
    seen[index(start)] = true;
    while let Some(c) = queue.pop_front() {
        if c == goal {
            return true;
        }
        let [x, y, z] = c;
        let steps: [(usize, usize, usize, bool); 6] = [
            (x.wrapping_sub(1), y, z, x > 0),
            (x + 1, y, z, x + 1 < nx),
            (x, y.wrapping_sub(1), z, y > 0),
            (x, y + 1, z, y + 1 < ny),
            (x, y, z.wrapping_sub(1), z > 0),
            (x, y, z + 1, z + 1 < nz),
        ];
        for (x, y, z, ok) in steps {
            let n = [x, y, z];
            if ok && !seen[index(n)] {
                seen[index(n)] = true;
                if free(n) {
                    queue.push_back(n);
                }
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn distances_match_the_shapes() {
        let p = Vector::new(1.0, 0.0, 1.0);
        let ball = Obstacle::Sphere {
            centre: [0.0, 0.0, 1.0],
            radius: 0.5,
        };
        assert!((distance_to(&ball, p) - 0.5).abs() < 1e-6);
        let boxed = Obstacle::Box {
            centre: [0.0, 0.0, 1.0],
            half_extents: [0.25, 0.25, 0.25],
        };
        assert!((distance_to(&boxed, p) - 0.75).abs() < 1e-6);
        assert!(distance_to(&boxed, Vector::new(0.0, 0.0, 1.0)) < 0.0);
        let pillar = Obstacle::Cylinder {
            centre: [0.0, 0.0, 0.5],
            radius: 0.2,
            half_height: 0.5,
        };
        assert!((distance_to(&pillar, p) - (0.8f32.hypot(0.0))).abs() < 0.21);
        assert!((distance_to(&pillar, Vector::new(0.0, 0.0, 2.0)) - 1.0).abs() < 1e-6);
        let capsule = Obstacle::Capsule {
            centre: [0.0, 0.0, 1.0],
            radius: 0.1,
            half_height: 0.3,
        };
        assert!((distance_to(&capsule, Vector::new(0.0, 0.0, 2.0)) - 0.6).abs() < 1e-6);
    }

    #[test]
    fn a_wall_with_no_gap_has_no_clear_path_and_a_gap_makes_one() {
        let wall = |gap: bool| -> Vec<Obstacle> {
            let mut w = vec![Obstacle::Box {
                centre: [1.0, if gap { 2.5 } else { 0.0 }, 1.5],
                half_extents: [0.1, if gap { 1.5 } else { 5.0 }, 1.5],
            }];
            if gap {
                w.push(Obstacle::Box {
                    centre: [1.0, -2.5, 1.5],
                    half_extents: [0.1, 1.5, 1.5],
                });
            }
            w
        };
        let (a, b) = (Vector::new(0.0, 0.0, 1.0), Vector::new(2.0, 0.0, 1.0));
        assert!(!clear_path(&wall(false), a, b, 0.2));
        assert!(clear_path(&wall(true), a, b, 0.2));
    }

    #[test]
    fn layouts_differ_by_seed_and_keep_their_pads_and_a_path_clear() {
        let cfg = Delivery3dConfig::default();
        let mut pads = Vec::new();
        for seed in 0..30 {
            let l = draw(&cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
            let d = l.pad.length();
            assert!((2.0..=5.0).contains(&d), "{d}");
            let n = l.obstacles.len();
            assert!((2..=5).contains(&n), "{n}");
            for p in [l.start, l.pad] {
                let c = column_clearance(&l.obstacles, p, cfg.cruise_height);
                assert!(c >= cfg.pad_clearance, "seed {seed}: {c}");
            }
            let up = Vector::new(0.0, 0.0, cfg.cruise_height);
            assert!(clear_path(&l.obstacles, up, l.pad + up, cfg.path_clearance));
            pads.push(l.pad);
        }
        pads.dedup();
        assert_eq!(pads.len(), 30);
    }
}
