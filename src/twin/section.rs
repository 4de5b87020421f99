//! The twin's section as an image, for people to look at (issue #23): the nodal temperature and
//! water fields rasterised on square pixels over the axisymmetric section, mirrored about the
//! axis so that it reads as the burger cut in half with the pan below it.
//!
//! ```text
//!   column 0                       axis                     column w − 1
//!   r = −r_max ┌───────────────────┼───────────────────┐ r = +r_max      row 0 (z = z_top)
//!              │      product      │      product      │
//!         ─────┴───────────────────┼───────────────────┴─────
//!                     pan          │          pan                       row h − 1
//! ```
//!
//! Each Q9 element is drawn as the eight triangles of its 3 × 3 nodes on their current (deformed)
//! positions, a field interpolated linearly within each. A pixel's value therefore lies between
//! the values of its triangle's nodes, and a field linear in r and z is drawn exactly. Values are
//! rounded to 0.01 (°C, kg/m³), and the ranges published with the image are those of its pixels,
//! so a colour scale drawn from them spans exactly what the image shows.

use serde::{Deserialize, Serialize};

use crate::fem::element::Q9_GRID;
use crate::fem::mesh::{Body, Mesh};
use crate::twin::{NodeSample, Twin};

/// Pixels across the mirrored section by default: 0.46 mm each for the 50 mm burger.
pub const DEFAULT_WIDTH_PX: usize = 240;
/// The image reaches this far beyond the product's undeformed radius, and this far above its
/// undeformed top (fractions of its radius and height): the shrinking product stays inside,
/// swelling or thickening included.
const RADIAL_MARGIN: f64 = 0.1;
const TOP_MARGIN: f64 = 0.25;

/// Where the pixels of a section lie: fixed per mesh, so every image of a twin has one size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionGrid {
    pub width_px: usize,
    pub height_px: usize,
    /// Side of a square pixel (m).
    pub pixel_m: f64,
    /// Column 0 begins at r = −r_max_m, the last column ends at +r_max_m (m).
    pub r_max_m: f64,
    /// Row 0 begins at this height (m).
    pub z_top_m: f64,
}

impl SectionGrid {
    /// The grid over the product of `mesh` (and the pan under it), `width_px` pixels across.
    pub fn for_mesh(mesh: &Mesh, width_px: usize) -> SectionGrid {
        let width_px = width_px.max(2);
        let product = || mesh.product_nodes.clone().map(|n| mesh.nodes[n]);
        let radius_m = product().map(|[r, _]| r).fold(0.0, f64::max);
        let (bottom_m, top_m) = product().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), [_, z]| {
            (lo.min(z), hi.max(z))
        });
        let lowest_m = mesh.nodes.iter().map(|[_, z]| *z).fold(bottom_m, f64::min);
        let r_max_m = radius_m * (1.0 + RADIAL_MARGIN);
        let pixel_m = 2.0 * r_max_m / width_px as f64;
        let height_px = ((top_m + TOP_MARGIN * (top_m - bottom_m) - lowest_m) / pixel_m)
            .ceil()
            .max(1.0) as usize;
        // The bottom row's centres half a pixel above the lowest node: inside the body there.
        let z_top_m = lowest_m + height_px as f64 * pixel_m;
        SectionGrid {
            width_px,
            height_px,
            pixel_m,
            r_max_m,
            z_top_m,
        }
    }

    /// The centre (signed r, z) of pixel (column, row) (m).
    fn centre(&self, column: usize, row: usize) -> [f64; 2] {
        [
            -self.r_max_m + (column as f64 + 0.5) * self.pixel_m,
            self.z_top_m - (row as f64 + 0.5) * self.pixel_m,
        ]
    }
}

/// `twin/{id}/section`: the section's temperature and water content, one image of each.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Section {
    /// Time since the product was placed (s).
    pub time_s: f64,
    pub width_px: usize,
    pub height_px: usize,
    /// Side of a square pixel (m).
    pub pixel_m: f64,
    /// Column 0 begins at r = −r_max_m (the section mirrored about the axis), the last column
    /// ends at +r_max_m (m).
    pub r_max_m: f64,
    /// Row 0 begins at this height, each row one pixel lower (m).
    pub z_top_m: f64,
    /// Temperature at each pixel's centre (°C), rows from the top, null where there is neither
    /// product nor pan.
    pub temperature_c: Vec<Option<f32>>,
    /// Water concentration c_w at each pixel's centre (kg/m³), null outside the product.
    pub water_kg_m3: Vec<Option<f32>>,
    /// The range of the temperature pixels (°C) and of the water pixels (kg/m³); null when the
    /// image has none.
    pub temperature_min_c: Option<f64>,
    pub temperature_max_c: Option<f64>,
    pub water_min_kg_m3: Option<f64>,
    pub water_max_kg_m3: Option<f64>,
}

/// The colour map of the section's images, low to high (the page's, `src/view/page/view.js`):
/// perceptually ordered, dark to light, so an image's pixels can be read back to their values.
pub const HEAT_STOPS: [[u8; 3]; 10] = [
    [0x00, 0x00, 0x04],
    [0x1b, 0x0c, 0x41],
    [0x4a, 0x0c, 0x6b],
    [0x78, 0x1c, 0x6d],
    [0xa5, 0x2c, 0x60],
    [0xcf, 0x44, 0x46],
    [0xed, 0x69, 0x25],
    [0xfb, 0x9b, 0x06],
    [0xf7, 0xd1, 0x3d],
    [0xfc, 0xff, 0xa4],
];
/// The colour of pixels with neither product nor pan.
pub const OUTSIDE_RGB: [u8; 3] = [0xee, 0xf1, 0xf5];

/// The colour of a fraction `f` of the scale, interpolated linearly between [`HEAT_STOPS`].
pub fn heat_colour(f: f64) -> [u8; 3] {
    let x = f.clamp(0.0, 1.0) * (HEAT_STOPS.len() - 1) as f64;
    let k = (x.floor() as usize).min(HEAT_STOPS.len() - 2);
    let t = x - k as f64;
    let (a, b) = (HEAT_STOPS[k], HEAT_STOPS[k + 1]);
    std::array::from_fn(|c| (a[c] as f64 + t * (b[c] as f64 - a[c] as f64)).round() as u8)
}

/// What is drawn: the mesh's elements and, per node, its current position (m), temperature (°C)
/// and water concentration (kg/m³, NaN where there is none).
pub struct Fields<'a> {
    pub elements: &'a [[usize; 9]],
    pub element_body: &'a [Body],
    pub positions_m: &'a [[f64; 2]],
    pub temperature_c: &'a [f64],
    pub water_kg_m3: &'a [f64],
}

impl Section {
    /// The section of `twin` now, on `grid` (made by [`SectionGrid::for_mesh`] of its mesh).
    pub fn of(twin: &Twin, grid: &SectionGrid) -> Section {
        Section::of_nodes(&twin.model().mesh, &twin.snapshot(), grid, twin.outputs().time_s)
    }

    /// The section of a snapshot `nodes` of a twin on `mesh` (its [`Twin::snapshot`]).
    pub fn of_nodes(mesh: &Mesh, nodes: &[NodeSample], grid: &SectionGrid, time_s: f64) -> Section {
        let positions_m: Vec<[f64; 2]> = nodes
            .iter()
            .map(|n| [n.r_m + n.displacement_r_m, n.z_m + n.displacement_z_m])
            .collect();
        let temperature_c: Vec<f64> = nodes.iter().map(|n| n.temperature_c).collect();
        let water_kg_m3: Vec<f64> = nodes.iter().map(|n| n.water_kg_m3).collect();
        let fields = Fields {
            elements: &mesh.elements,
            element_body: &mesh.element_body,
            positions_m: &positions_m,
            temperature_c: &temperature_c,
            water_kg_m3: &water_kg_m3,
        };
        Section::draw(&fields, grid, time_s)
    }

    /// Rasterises `fields` on `grid`.
    pub fn draw(fields: &Fields, grid: &SectionGrid, time_s: f64) -> Section {
        let pixels = grid.width_px * grid.height_px;
        let mut temperature_c = vec![None; pixels];
        let mut water_kg_m3 = vec![None; pixels];
        for (element, body) in fields.elements.iter().zip(fields.element_body) {
            for triangle in triangles(element) {
                for side in [1.0, -1.0] {
                    let corners = triangle.map(|n| {
                        let [r, z] = fields.positions_m[n];
                        [side * r, z]
                    });
                    cover(grid, &corners, |pixel, weights| {
                        let at = |values: &[f64]| -> f64 { (0..3).map(|k| weights[k] * values[triangle[k]]).sum() };
                        temperature_c[pixel] = Some(rounded(at(fields.temperature_c)));
                        if *body == Body::Product {
                            let w = at(fields.water_kg_m3);
                            water_kg_m3[pixel] = w.is_finite().then(|| rounded(w));
                        }
                    });
                }
            }
        }
        let (temperature_min_c, temperature_max_c) = range(&temperature_c);
        let (water_min_kg_m3, water_max_kg_m3) = range(&water_kg_m3);
        Section {
            time_s,
            width_px: grid.width_px,
            height_px: grid.height_px,
            pixel_m: grid.pixel_m,
            r_max_m: grid.r_max_m,
            z_top_m: grid.z_top_m,
            temperature_c,
            water_kg_m3,
            temperature_min_c,
            temperature_max_c,
            water_min_kg_m3,
            water_max_kg_m3,
        }
    }
}

impl Section {
    /// The temperature image in rgb8, rows from the top: each pixel coloured by [`heat_colour`]
    /// over the image's own range, [`OUTSIDE_RGB`] where there is nothing.
    pub fn temperature_rgb8(&self) -> Vec<u8> {
        let (lo, hi) = (
            self.temperature_min_c.unwrap_or(0.0),
            self.temperature_max_c.unwrap_or(1.0),
        );
        let span = if hi > lo { hi - lo } else { 1.0 };
        self.temperature_c
            .iter()
            .flat_map(|v| v.map_or(OUTSIDE_RGB, |t| heat_colour((t as f64 - lo) / span)))
            .collect()
    }
}

/// The eight triangles (global nodes, counter-clockwise) of a Q9 element's 3 × 3 nodes.
fn triangles(element: &[usize; 9]) -> impl Iterator<Item = [usize; 3]> + '_ {
    (0..2).flat_map(move |j| {
        (0..2).flat_map(move |i| {
            let node = |di: usize, dj: usize| element[Q9_GRID[j + dj][i + di]];
            [
                [node(0, 0), node(1, 0), node(1, 1)],
                [node(0, 0), node(1, 1), node(0, 1)],
            ]
        })
    })
}

/// Visits the pixels whose centres lie in the triangle `corners` (signed r, z in m) with each
/// centre's barycentric weights.
fn cover(grid: &SectionGrid, corners: &[[f64; 2]; 3], mut visit: impl FnMut(usize, [f64; 3])) {
    let [a, b, c] = *corners;
    let area2 = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
    // A triangle with no area (a collapsed element, or one on the axis) covers no centre.
    if area2.abs() <= f64::EPSILON * grid.pixel_m * grid.pixel_m {
        return;
    }
    let (r_lo, r_hi) = (a[0].min(b[0]).min(c[0]), a[0].max(b[0]).max(c[0]));
    let (z_lo, z_hi) = (a[1].min(b[1]).min(c[1]), a[1].max(b[1]).max(c[1]));
    let column = |r: f64| ((r + grid.r_max_m) / grid.pixel_m - 0.5).clamp(0.0, grid.width_px as f64 - 1.0);
    let row = |z: f64| ((grid.z_top_m - z) / grid.pixel_m - 0.5).clamp(0.0, grid.height_px as f64 - 1.0);
    for y in row(z_hi).floor() as usize..=row(z_lo).ceil() as usize {
        for x in column(r_lo).floor() as usize..=column(r_hi).ceil() as usize {
            let p = grid.centre(x, y);
            let wa = ((b[0] - p[0]) * (c[1] - p[1]) - (c[0] - p[0]) * (b[1] - p[1])) / area2;
            let wb = ((c[0] - p[0]) * (a[1] - p[1]) - (a[0] - p[0]) * (c[1] - p[1])) / area2;
            let wc = 1.0 - wa - wb;
            // Centres on a shared edge belong to both triangles: the field is continuous there.
            const ON_EDGE: f64 = -1e-12;
            if wa >= ON_EDGE && wb >= ON_EDGE && wc >= ON_EDGE {
                visit(y * grid.width_px + x, [wa, wb, wc]);
            }
        }
    }
}

fn rounded(x: f64) -> f32 {
    ((x * 100.0).round() / 100.0) as f32
}

fn range(values: &[Option<f32>]) -> (Option<f64>, Option<f64>) {
    // As published: the f32 pixel read back to two decimals.
    let drawn = values.iter().flatten().map(|&v| (v as f64 * 100.0).round() / 100.0);
    let lo = drawn.clone().reduce(f64::min);
    let hi = drawn.reduce(f64::max);
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One distorted Q9 element of product (r 5–25 mm, z 0–15 mm) and one of pan below it.
    fn two_elements() -> (Vec<[usize; 9]>, Vec<Body>, Vec<[f64; 2]>) {
        let corners =
            |r0: f64, r1: f64, z0: f64, z1: f64, lean: f64| [[r0, z0], [r1, z0], [r1 + lean, z1], [r0 + lean, z1]];
        let q9 = |c: [[f64; 2]; 4]| -> [[f64; 2]; 9] {
            let mid = |a: [f64; 2], b: [f64; 2]| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
            let centre = mid(mid(c[0], c[1]), mid(c[2], c[3]));
            [
                c[0],
                c[1],
                c[2],
                c[3],
                mid(c[0], c[1]),
                mid(c[1], c[2]),
                mid(c[2], c[3]),
                mid(c[3], c[0]),
                centre,
            ]
        };
        let product = q9(corners(0.005, 0.025, 0.0, 0.015, -0.003));
        let pan = q9(corners(0.0, 0.03, -0.005, 0.0, 0.0));
        let positions: Vec<[f64; 2]> = pan.iter().chain(product.iter()).copied().collect();
        let elements = vec![std::array::from_fn(|k| k), std::array::from_fn(|k| 9 + k)];
        (elements, vec![Body::Pan, Body::Product], positions)
    }

    fn draw(
        elements: &[[usize; 9]],
        body: &[Body],
        positions: &[[f64; 2]],
        temperature: &[f64],
        water: &[f64],
        grid: &SectionGrid,
        time_s: f64,
    ) -> Section {
        let fields = Fields {
            elements,
            element_body: body,
            positions_m: positions,
            temperature_c: temperature,
            water_kg_m3: water,
        };
        Section::draw(&fields, grid, time_s)
    }

    fn grid() -> SectionGrid {
        SectionGrid {
            width_px: 120,
            height_px: 50,
            pixel_m: 0.0005,
            r_max_m: 0.03,
            z_top_m: 0.02,
        }
    }

    #[test]
    fn a_field_linear_in_r_and_z_is_drawn_exactly_on_both_sides_of_the_axis() {
        let (elements, body, positions) = two_elements();
        let linear = |[r, z]: [f64; 2]| 20.0 + 1500.0 * r + 4000.0 * z;
        let temperature: Vec<f64> = positions.iter().map(|&p| linear(p)).collect();
        let water: Vec<f64> = positions.iter().map(|&p| 700.0 - 2000.0 * p[1]).collect();
        let g = grid();
        let section = draw(&elements, &body, &positions, &temperature, &water, &g, 12.0);
        let mut drawn = 0;
        for row in 0..g.height_px {
            for column in 0..g.width_px {
                let Some(t) = section.temperature_c[row * g.width_px + column] else {
                    continue;
                };
                let [r, z] = g.centre(column, row);
                assert!(
                    (t as f64 - linear([r.abs(), z])).abs() <= 0.006,
                    "pixel ({column}, {row})"
                );
                drawn += 1;
            }
        }
        assert!(drawn > 500, "{drawn} pixels drawn");
    }

    #[test]
    fn the_images_cover_the_two_bodies_and_water_only_the_product() {
        let (elements, body, positions) = two_elements();
        let temperature = vec![50.0; positions.len()];
        let water: Vec<f64> = (0..positions.len())
            .map(|n| if n < 9 { f64::NAN } else { 700.0 })
            .collect();
        let g = grid();
        let section = draw(&elements, &body, &positions, &temperature, &water, &g, 0.0);
        let area = |values: &[Option<f32>]| values.iter().flatten().count() as f64 * g.pixel_m * g.pixel_m;
        // Mirrored: twice each element's area (product 20 × 15 mm leaning, pan 30 × 5 mm).
        let product_m2 = 2.0 * 0.020 * 0.015;
        let pan_m2 = 2.0 * 0.030 * 0.005;
        // Within a pixel's width along the outlines (≈ 0.2 m of outline).
        let tolerance_m2 = 0.2 * g.pixel_m;
        assert!((area(&section.water_kg_m3) - product_m2).abs() < tolerance_m2);
        assert!((area(&section.temperature_c) - product_m2 - pan_m2).abs() < tolerance_m2);
        assert_eq!(section.water_min_kg_m3, Some(700.0));
        assert_eq!(section.temperature_max_c, Some(50.0));
    }

    #[test]
    fn every_pixel_lies_within_its_nodes_range_and_the_published_range_is_the_pixels() {
        let (elements, body, positions) = two_elements();
        // A field far from linear: the drawn values stay within the nodal extremes.
        let temperature: Vec<f64> = (0..positions.len())
            .map(|n| 20.0 + ((n * 37) % 11) as f64 * 9.3)
            .collect();
        let water = vec![f64::NAN; positions.len()];
        let section = draw(&elements, &body, &positions, &temperature, &water, &grid(), 0.0);
        let pixels: Vec<f64> = section
            .temperature_c
            .iter()
            .flatten()
            .map(|&v| (v as f64 * 100.0).round() / 100.0)
            .collect();
        let (lo, hi) = (
            pixels.iter().copied().fold(f64::INFINITY, f64::min),
            pixels.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        let nodal_lo = temperature.iter().copied().fold(f64::INFINITY, f64::min);
        let nodal_hi = temperature.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(
            lo >= nodal_lo - 0.005 && hi <= nodal_hi + 0.005,
            "{lo}..{hi} within {nodal_lo}..{nodal_hi}"
        );
        assert_eq!(
            (section.temperature_min_c, section.temperature_max_c),
            (Some(lo), Some(hi))
        );
        assert_eq!(
            (section.water_min_kg_m3, section.water_max_kg_m3),
            (None, None),
            "no water anywhere"
        );
    }

    #[test]
    fn the_colour_map_runs_dark_to_light_and_the_image_colours_the_pixels_range() {
        assert_eq!(heat_colour(0.0), HEAT_STOPS[0]);
        assert_eq!(heat_colour(1.0), HEAT_STOPS[9]);
        assert_eq!(heat_colour(-3.0), HEAT_STOPS[0]);
        let luminance = |c: [u8; 3]| 0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64;
        let samples: Vec<f64> = (0..=100).map(|k| luminance(heat_colour(k as f64 / 100.0))).collect();
        assert!(samples.windows(2).all(|w| w[1] >= w[0] - 1.0), "{samples:?}");
        let (elements, body, positions) = two_elements();
        let temperature: Vec<f64> = positions.iter().map(|p| 20.0 + 4000.0 * p[1]).collect();
        let section = draw(
            &elements,
            &body,
            &positions,
            &temperature,
            &[f64::NAN; 18],
            &grid(),
            0.0,
        );
        let rgb = section.temperature_rgb8();
        assert_eq!(rgb.len(), 3 * section.temperature_c.len());
        for (pixel, value) in rgb.chunks(3).zip(&section.temperature_c) {
            match value {
                None => assert_eq!(pixel, OUTSIDE_RGB),
                Some(t) if Some((*t as f64 * 100.0).round() / 100.0) == section.temperature_min_c => {
                    assert_eq!(pixel, HEAT_STOPS[0])
                }
                _ => {}
            }
        }
    }

    #[test]
    fn a_twins_grid_holds_its_product_and_the_pan_below() {
        let scene = crate::scene::Scene::load("twin-config/burger-f2.toml").unwrap();
        let twin = Twin::new(scene).unwrap();
        let mesh = &twin.model().mesh;
        let grid = SectionGrid::for_mesh(mesh, DEFAULT_WIDTH_PX);
        assert_eq!(grid.width_px, DEFAULT_WIDTH_PX);
        assert!((grid.r_max_m - 0.055).abs() < 1e-9, "{}", grid.r_max_m);
        let section = Section::of(&twin, &grid);
        assert_eq!(section.temperature_c.len(), grid.width_px * grid.height_px);
        // The bottom row is pan, the top row above the product is empty.
        let row = |y: usize| &section.temperature_c[y * grid.width_px..(y + 1) * grid.width_px];
        assert!(row(grid.height_px - 1).iter().all(Option::is_some));
        assert!(row(0).iter().all(Option::is_none));
        assert!(row(grid.height_px - 1)
            .iter()
            .zip(&section.water_kg_m3[(grid.height_px - 1) * grid.width_px..])
            .all(|(_, w)| w.is_none()));
        assert!(section.water_min_kg_m3.is_some());
    }
}
