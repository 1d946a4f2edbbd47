//! Collision meshes of a URDF: where a mesh file named in the URDF is on this machine, and its
//! vertices (STL, binary or ASCII; the format ur_description and most ROS arm packages use for
//! their collision meshes). `package://PKG/PATH` is looked up as ROS does: `DIR/PKG/PATH` for each
//! `DIR` of the package folders given and of `ROS_PACKAGE_PATH` (ROS 1), and
//! `PREFIX/share/PKG/PATH` for each `PREFIX` of `AMENT_PREFIX_PATH` (ROS 2); `file://PATH` is
//! `PATH`; any other name is relative to the URDF's folder. Vertices are in the mesh file's own
//! units, which URDF takes as metres (before the element's `scale`).

use std::path::{Path, PathBuf};

use nalgebra::Point3;

use crate::error::{Error, Result};

/// Where `package://` names are looked for.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PackageSearch {
    /// Folders holding packages (`DIR/PKG`), searched first, in order.
    pub package_dirs: Vec<PathBuf>,
    /// Install prefixes (`PREFIX/share/PKG`), searched after.
    pub prefixes: Vec<PathBuf>,
}

impl PackageSearch {
    /// `extra` folders first, then `ROS_PACKAGE_PATH`'s, then `AMENT_PREFIX_PATH`'s prefixes.
    pub fn from_env(extra: &[PathBuf]) -> Self {
        let split = |var: &str| -> Vec<PathBuf> {
            std::env::var_os(var)
                .map(|v| {
                    std::env::split_paths(&v)
                        .filter(|p| !p.as_os_str().is_empty())
                        .collect()
                })
                .unwrap_or_default()
        };
        let mut package_dirs = extra.to_vec();
        package_dirs.extend(split("ROS_PACKAGE_PATH"));
        PackageSearch {
            package_dirs,
            prefixes: split("AMENT_PREFIX_PATH"),
        }
    }
}

/// The file a URDF mesh name stands for, if it exists (module doc for the rules).
pub fn resolve(filename: &str, urdf_dir: Option<&Path>, search: &PackageSearch) -> Option<PathBuf> {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (package, path) = rest.split_once('/')?;
        let in_dirs = search
            .package_dirs
            .iter()
            .map(|d| d.join(package).join(path));
        let in_prefixes = search
            .prefixes
            .iter()
            .map(|p| p.join("share").join(package).join(path));
        return in_dirs.chain(in_prefixes).find(|p| p.is_file());
    }
    let path = match filename.strip_prefix("file://") {
        Some(p) => PathBuf::from(p),
        None => match urdf_dir {
            Some(d) if Path::new(filename).is_relative() => d.join(filename),
            _ => PathBuf::from(filename),
        },
    };
    path.is_file().then_some(path)
}

/// Largest triangle count read from one STL file (bounds the allocation for a corrupt file).
const MAX_TRIANGLES: u64 = 20_000_000;

/// The vertices of the STL file at `path` (three per triangle, repeated where triangles share
/// them). Binary STL is recognised by its size (84 + 50 bytes per triangle), ASCII by its
/// `solid` / `vertex` lines. Errors name the file.
pub fn read_stl_vertices(path: &Path) -> Result<Vec<Point3<f64>>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_stl(&bytes).map_err(|m| Error::invalid_file(path, m))
}

fn parse_stl(bytes: &[u8]) -> std::result::Result<Vec<Point3<f64>>, String> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        if n <= MAX_TRIANGLES && 84 + 50 * n == bytes.len() as u64 {
            let mut out = Vec::with_capacity(3 * n as usize);
            for t in bytes[84..].chunks_exact(50) {
                for v in 0..3 {
                    let f = |k: usize| {
                        let o = 12 + 12 * v + 4 * k;
                        f32::from_le_bytes([t[o], t[o + 1], t[o + 2], t[o + 3]]) as f64
                    };
                    out.push(Point3::new(f(0), f(1), f(2)));
                }
            }
            return finite(out);
        }
    }
    let text = std::str::from_utf8(bytes).map_err(|_| {
        "is neither a binary STL (its size does not match its triangle count) nor ASCII STL"
            .to_string()
    })?;
    if !text.trim_start().starts_with("solid") {
        return Err("is not an STL mesh (no binary triangle count matches its size, and it does not start with `solid`)".into());
    }
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        if words.next() != Some("vertex") {
            continue;
        }
        let xyz: Vec<f64> = words
            .map(str::parse)
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| {
                format!(
                    "line {}: a vertex needs three numbers: {}",
                    i + 1,
                    line.trim()
                )
            })?;
        let [x, y, z] = xyz[..] else {
            return Err(format!(
                "line {}: a vertex needs three numbers: {}",
                i + 1,
                line.trim()
            ));
        };
        out.push(Point3::new(x, y, z));
    }
    finite(out)
}

fn finite(v: Vec<Point3<f64>>) -> std::result::Result<Vec<Point3<f64>>, String> {
    if v.is_empty() {
        return Err("holds no triangle".into());
    }
    if !v.iter().all(|p| p.coords.iter().all(|c| c.is_finite())) {
        return Err("has a vertex that is not a finite number".into());
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn binary_stl(triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        // a binary STL's header may start with "solid" too: the size decides
        b[..5].copy_from_slice(b"solid");
        b.extend((triangles.len() as u32).to_le_bytes());
        for t in triangles {
            b.extend([0u8; 12]);
            for v in t {
                for c in v {
                    b.extend(c.to_le_bytes());
                }
            }
            b.extend([0u8; 2]);
        }
        b
    }

    #[test]
    fn binary_and_ascii_stl_give_the_same_vertices() {
        let tri = [[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.2, 0.5]]];
        let bin = parse_stl(&binary_stl(&tri)).unwrap();
        let ascii = parse_stl(
            b"solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 0.1 0 0\n   \
              vertex 0 0.2 0.5\n  endloop\n endfacet\nendsolid x\n",
        )
        .unwrap();
        assert_eq!(bin.len(), 3);
        for (a, b) in bin.iter().zip(&ascii) {
            assert!((a - b).norm() < 1e-7, "{a} {b}");
        }
        assert!((bin[2] - Point3::new(0.0, 0.2, 0.5)).norm() < 1e-7);
    }

    #[test]
    fn a_file_that_is_no_stl_is_refused() {
        assert!(parse_stl(b"PK\x03\x04 not a mesh").is_err());
        assert!(parse_stl(b"solid empty\nendsolid empty\n").is_err());
        assert!(parse_stl(b"solid x\n vertex 1 2\n").is_err());
        // a binary file whose count does not match its size
        let mut b = binary_stl(&[[[0.0; 3]; 3]]);
        b.pop();
        assert!(parse_stl(&b).is_err());
    }

    #[test]
    fn package_names_are_found_in_package_folders_and_prefixes() {
        let dir = std::env::temp_dir().join(format!("surfmap_mesh_{}", std::process::id()));
        let in_pkg = dir.join("src/arm_description/meshes/a.stl");
        let in_prefix = dir.join("install/share/tool_description/b.stl");
        for f in [&in_pkg, &in_prefix] {
            std::fs::create_dir_all(f.parent().unwrap()).unwrap();
            std::fs::write(f, b"x").unwrap();
        }
        let search = PackageSearch {
            package_dirs: vec![dir.join("src")],
            prefixes: vec![dir.join("install")],
        };
        assert_eq!(
            resolve("package://arm_description/meshes/a.stl", None, &search),
            Some(in_pkg.clone())
        );
        assert_eq!(
            resolve("package://tool_description/b.stl", None, &search),
            Some(in_prefix.clone())
        );
        assert_eq!(resolve("package://missing/a.stl", None, &search), None);
        assert_eq!(
            resolve(
                "meshes/a.stl",
                Some(&dir.join("src/arm_description")),
                &search
            ),
            Some(in_pkg.clone())
        );
        let file_url = format!("file://{}", in_prefix.display());
        assert_eq!(resolve(&file_url, None, &search), Some(in_prefix));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
