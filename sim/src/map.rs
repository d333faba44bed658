//! Maps: the arena size and its static walls, read from TOML files a user can write.
//!
//! ```toml
//! name = "five-rooms"
//! width = 60.0            # arena centred on the origin
//! height = 32.0
//! wall_thickness = 0.4
//! walls = [[x1, y1, x2, y2], ...]   # straight pieces between two points
//! ```

use crate::error::MapError;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

/// The built-in maps, by name.
pub const BUILTIN_MAPS: &[(&str, &str)] = &[
    ("five-rooms", include_str!("../maps/five-rooms.toml")),
    (
        "five-rooms-seed",
        include_str!("../maps/five-rooms-seed.toml"),
    ),
];

/// A map as written in its file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Map {
    pub name: String,
    pub width: f32,
    pub height: f32,
    pub wall_thickness: f32,
    pub walls: Vec<[f32; 4]>,
}

impl Map {
    /// A built-in map by name, or a map file by path.
    pub fn load(name_or_path: &str) -> Result<Map, MapError> {
        if let Some((_, text)) = BUILTIN_MAPS.iter().find(|(n, _)| *n == name_or_path) {
            return Map::from_toml(text, name_or_path);
        }
        let text = std::fs::read_to_string(name_or_path).map_err(|e| MapError::Io {
            source_name: name_or_path.to_string(),
            message: if e.kind() == std::io::ErrorKind::NotFound {
                let names: Vec<&str> = BUILTIN_MAPS.iter().map(|(n, _)| *n).collect();
                format!(
                    "no such file, and not a built-in map ({})",
                    names.join(", ")
                )
            } else {
                e.to_string()
            },
        })?;
        Map::from_toml(&text, name_or_path)
    }

    /// Parses and checks a map document.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Map, MapError> {
        let map: Map = toml::from_str(text).map_err(|e| MapError::Parse {
            source_name: source_name.to_string(),
            position: crate::layers::toml_position(text, &e),
            message: e.message().trim_end().to_string(),
        })?;
        map.check().map_err(|reason| MapError::Invalid {
            source_name: source_name.to_string(),
            reason,
        })?;
        Ok(map)
    }

    /// Half the arena's width and height.
    pub fn half_extents(&self) -> Vector2<f32> {
        Vector2::new(self.width / 2.0, self.height / 2.0)
    }

    /// The wall pieces as point pairs.
    pub fn segments(&self) -> impl Iterator<Item = (Point2<f32>, Point2<f32>)> + '_ {
        self.walls
            .iter()
            .map(|w| (Point2::new(w[0], w[1]), Point2::new(w[2], w[3])))
    }

    fn check(&self) -> Result<(), String> {
        let finite_pos = |v: f32| v.is_finite() && v > 0.0;
        if !finite_pos(self.width)
            || !finite_pos(self.height)
            || self.width > 100_000.0
            || self.height > 100_000.0
        {
            return Err(format!(
                "arena size {} x {} must be positive and at most 100000 m",
                self.width, self.height
            ));
        }
        if !finite_pos(self.wall_thickness)
            || self.wall_thickness > self.width.min(self.height) / 2.0
        {
            return Err(format!(
                "wall_thickness {} must be positive and below half the arena size",
                self.wall_thickness
            ));
        }
        let h = self.half_extents();
        for (i, w) in self.walls.iter().enumerate() {
            if w.iter().any(|v| !v.is_finite()) {
                return Err(format!("wall {i} {w:?} has a non-finite coordinate"));
            }
            let (a, b) = (Point2::new(w[0], w[1]), Point2::new(w[2], w[3]));
            if (b - a).norm() < 1e-4 {
                return Err(format!("wall {i} {w:?} has zero length"));
            }
            for p in [a, b] {
                if p.x.abs() > h.x + 1e-4 || p.y.abs() > h.y + 1e-4 {
                    return Err(format!(
                        "wall {i} {w:?} lies outside the arena (x in [{}, {}], y in [{}, {}])",
                        -h.x, h.x, -h.y, h.y
                    ));
                }
            }
        }
        Ok(())
    }
}
