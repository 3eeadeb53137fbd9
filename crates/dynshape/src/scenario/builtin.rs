//! Built-in scenarios, shipped as TOML files in `crates/dynshape/scenarios/`.

/// `(name, TOML text)` of every built-in scenario.
const BUILTINS: &[(&str, &str)] = &[
    ("hexagon", include_str!("../../scenarios/hexagon.toml")),
    ("three_finger_prism", include_str!("../../scenarios/three_finger_prism.toml")),
    ("peg", include_str!("../../scenarios/peg.toml")),
    ("peg_offset", include_str!("../../scenarios/peg_offset.toml")),
    ("l_shape_x", include_str!("../../scenarios/l_shape_x.toml")),
    ("l_shape_y", include_str!("../../scenarios/l_shape_y.toml")),
    ("trifinger_peg", include_str!("../../scenarios/trifinger_peg.toml")),
    ("allegro_sugar_box", include_str!("../../scenarios/allegro_sugar_box.toml")),
    ("leap_peg", include_str!("../../scenarios/leap_peg.toml")),
];

/// The TOML text of a built-in scenario.
pub fn get(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// Names of the built-in scenarios.
pub fn names() -> Vec<&'static str> {
    BUILTINS.iter().map(|(n, _)| *n).collect()
}
