// Helpers shared by the integration tests (included with `mod common;`).
#![allow(dead_code)]

use hobtwin::scene::Scene;

/// Loads a scene shipped in twin-config/.
pub fn shipped(name: &str) -> Scene {
    Scene::load(format!("{}/twin-config/{name}", env!("CARGO_MANIFEST_DIR"))).expect("shipped scene loads")
}

/// Parses scene text, panicking with the error message if it is refused.
pub fn parse(text: &str) -> Scene {
    Scene::parse(text, std::path::Path::new("inline.toml")).unwrap_or_else(|e| panic!("{e}"))
}

/// A product-only scene with constant properties, a prescribed pan and given boundaries.
pub fn constant_product_scene(hc: f64, h_air: f64, extra: &str) -> String {
    format!(
        r#"
name = "constant-product"
duration_s = 300.0
[product]
radius_m = 0.05
height_m = 0.02
initial_temperature_c = 23.4
water_volume_fraction = 0.75
[product.material]
kind = "constant"
density_kg_m3 = 1000.0
specific_heat_j_kgk = 3500.0
conductivity_w_mk = 0.5
[pan]
model = "prescribed"
temperature_c = 140.0
[contact]
conductance_w_m2k = {hc}
[air]
temperature_c = 25.0
h_w_m2k = {h_air}
{extra}
"#
    )
}

/// A loopback TCP port free right now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .expect("a loopback port")
        .local_addr()
        .expect("its address")
        .port()
}
