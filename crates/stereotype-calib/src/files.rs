//! Calibration files: OpenCV FileStorage YAML/XML (`rig.yaml`, the OpenCV sample's
//! `intrinsics.yml`, `stereo_calib.xml`) and ROS `camera_info` YAML.
//!
//! The YAML reader is a small parser for the subset these files use: `%YAML:1.0` header,
//! `key: scalar`, `key: !!opencv-matrix` (or a plain mapping) with indented `rows`, `cols`,
//! `dt`, `data: [ … ]` (the list may span lines), and `key:` followed by `- item` lists.
//! Every error names the file and the field.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, Matrix3, Matrix3x4, Matrix4, Vector3};
use stereotype_core::{Rect, Size};
use stereotype_geom::Pose;

use crate::CalibError;
use crate::camera::{Camera, DistortionModel};
use crate::rectify::Rectification;

/// A node of a FileStorage document.
#[derive(Clone, Debug, PartialEq)]
pub enum Node {
    /// A scalar (number or string, unquoted).
    Scalar(String),
    /// A matrix (`!!opencv-matrix` or a ROS `rows/cols/data` mapping), row-major.
    Matrix(DMatrix<f64>),
    /// A sequence of scalars.
    List(Vec<String>),
    /// A mapping (nested keys that are not a matrix).
    Map(BTreeMap<String, Node>),
}

/// A parsed document: top-level keys in file order (`BTreeMap` for lookup).
#[derive(Clone, Debug, Default)]
pub struct Document {
    /// The file it came from (for error messages).
    pub path: PathBuf,
    /// Top-level nodes.
    pub nodes: BTreeMap<String, Node>,
}

fn file_err(path: &Path, field: &str, expected: impl Into<String>) -> CalibError {
    CalibError::File {
        path: path.to_path_buf(),
        field: field.to_string(),
        expected: expected.into(),
    }
}

impl Document {
    /// The node `key`, or an error naming file and field.
    pub fn get(&self, key: &str) -> Result<&Node, CalibError> {
        self.nodes
            .get(key)
            .ok_or_else(|| file_err(&self.path, key, "missing"))
    }

    /// A matrix of the given shape (`rows × cols`; a vector may be stored as either `n × 1` or
    /// `1 × n` when `rows == 1 || cols == 1`).
    pub fn matrix(&self, key: &str, rows: usize, cols: usize) -> Result<DMatrix<f64>, CalibError> {
        match self.get(key)? {
            Node::Matrix(m) => {
                if m.nrows() == rows && m.ncols() == cols {
                    Ok(m.clone())
                } else if (rows == 1 || cols == 1) && m.len() == rows * cols {
                    Ok(DMatrix::from_row_slice(rows, cols, m.as_slice()))
                } else {
                    Err(file_err(
                        &self.path,
                        key,
                        format!("a {rows}x{cols} matrix, found {}x{}", m.nrows(), m.ncols()),
                    ))
                }
            }
            _ => Err(file_err(&self.path, key, "a matrix")),
        }
    }

    /// A vector of any length (`1 × n` or `n × 1`).
    pub fn vector(&self, key: &str) -> Result<Vec<f64>, CalibError> {
        match self.get(key)? {
            Node::Matrix(m) if m.nrows() == 1 || m.ncols() == 1 => {
                Ok(m.transpose().as_slice().to_vec())
            }
            _ => Err(file_err(&self.path, key, "a 1xN or Nx1 matrix")),
        }
    }

    /// A number.
    pub fn number(&self, key: &str) -> Result<f64, CalibError> {
        match self.get(key)? {
            Node::Scalar(s) => s
                .trim()
                .parse()
                .map_err(|_| file_err(&self.path, key, format!("a number, found `{s}`"))),
            _ => Err(file_err(&self.path, key, "a number")),
        }
    }

    /// A string scalar.
    pub fn string(&self, key: &str) -> Result<String, CalibError> {
        match self.get(key)? {
            Node::Scalar(s) => Ok(s.trim().trim_matches('"').to_string()),
            _ => Err(file_err(&self.path, key, "a string")),
        }
    }
}

fn strip_comment(line: &str) -> &str {
    // '#' starts a comment outside quotes (our files never quote '#').
    match line.find('#') {
        Some(i) if !line[..i].contains('"') => &line[..i],
        _ => line,
    }
}

fn indent(line: &str) -> usize {
    line.len() - line.trim_start().len()
}

/// Parses FileStorage / ROS YAML text.
pub fn parse_yaml(text: &str, path: &Path) -> Result<Document, CalibError> {
    let lines: Vec<&str> = text.lines().map(strip_comment).collect();
    let mut i = 0;
    let mut nodes = BTreeMap::new();
    while i < lines.len() {
        let line = lines[i];
        let t = line.trim();
        if t.is_empty() || t.starts_with('%') || t == "---" || t == "..." {
            i += 1;
            continue;
        }
        if indent(line) != 0 {
            return Err(file_err(
                path,
                &format!("line {}", i + 1),
                "a top-level `key: value`",
            ));
        }
        let (key, node, next) = parse_entry(&lines, i, path)?;
        nodes.insert(key, node);
        i = next;
    }
    Ok(Document {
        path: path.to_path_buf(),
        nodes,
    })
}

/// Parses `key: value` at line `i` and its indented children; returns the next line index.
fn parse_entry(lines: &[&str], i: usize, path: &Path) -> Result<(String, Node, usize), CalibError> {
    let line = lines[i];
    let base = indent(line);
    let t = line.trim();
    let Some(colon) = t.find(':') else {
        return Err(file_err(
            path,
            &format!("line {}", i + 1),
            format!("`key: value`, found `{t}`"),
        ));
    };
    let key = t[..colon].trim().to_string();
    let rest = t[colon + 1..].trim();
    let is_matrix_tag = rest.starts_with("!!opencv-matrix");
    if !rest.is_empty() && !is_matrix_tag {
        // Inline scalar or flow list, possibly continued on following lines.
        if rest.starts_with('[') {
            let (vals, next) = collect_flow(lines, i, rest, path, &key)?;
            return Ok((key, Node::List(vals), next));
        }
        return Ok((key, Node::Scalar(rest.trim_matches('"').to_string()), i + 1));
    }
    // Children: lines with larger indentation (or `- item` at the same indentation).
    let mut j = i + 1;
    let mut children = BTreeMap::new();
    let mut list = Vec::new();
    while j < lines.len() {
        let l = lines[j];
        let lt = l.trim();
        if lt.is_empty() {
            j += 1;
            continue;
        }
        let ind = indent(l);
        if lt.starts_with("- ") || lt == "-" {
            if ind < base {
                break;
            }
            list.push(lt[1..].trim().trim_matches('"').to_string());
            j += 1;
            continue;
        }
        if ind <= base {
            break;
        }
        let (k, n, next) = parse_entry(lines, j, path)?;
        children.insert(k, n);
        j = next;
    }
    if !list.is_empty() {
        return Ok((key, Node::List(list), j));
    }
    let has_matrix = children.contains_key("rows")
        && children.contains_key("cols")
        && children.contains_key("data");
    if is_matrix_tag || has_matrix {
        let num = |f: &str| -> Result<usize, CalibError> {
            match children.get(f) {
                Some(Node::Scalar(s)) => s
                    .trim()
                    .parse()
                    .map_err(|_| file_err(path, &format!("{key}.{f}"), "an integer")),
                _ => Err(file_err(path, &format!("{key}.{f}"), "an integer")),
            }
        };
        let (rows, cols) = (num("rows")?, num("cols")?);
        let data = match children.get("data") {
            Some(Node::List(v)) => v,
            _ => return Err(file_err(path, &format!("{key}.data"), "a list `[ … ]`")),
        };
        if data.len() != rows * cols {
            return Err(file_err(
                path,
                &format!("{key}.data"),
                format!(
                    "{} values ({rows}x{cols}), found {}",
                    rows * cols,
                    data.len()
                ),
            ));
        }
        let mut vals = Vec::with_capacity(data.len());
        for (k, s) in data.iter().enumerate() {
            vals.push(s.trim().parse::<f64>().map_err(|_| {
                file_err(
                    path,
                    &format!("{key}.data[{k}]"),
                    format!("a number, found `{s}`"),
                )
            })?);
        }
        return Ok((
            key,
            Node::Matrix(DMatrix::from_row_slice(rows, cols, &vals)),
            j,
        ));
    }
    Ok((key, Node::Map(children), j))
}

fn collect_flow(
    lines: &[&str],
    i: usize,
    first: &str,
    path: &Path,
    key: &str,
) -> Result<(Vec<String>, usize), CalibError> {
    let mut buf = first.to_string();
    let mut j = i + 1;
    while !buf.contains(']') {
        if j >= lines.len() {
            return Err(file_err(path, key, "a list closed by `]`"));
        }
        buf.push(' ');
        buf.push_str(lines[j].trim());
        j += 1;
    }
    let inner = &buf[buf.find('[').unwrap_or(0) + 1..buf.rfind(']').unwrap_or(buf.len())];
    let vals = inner
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    Ok((vals, j))
}

/// Parses an OpenCV FileStorage XML document (matrices with `type_id="opencv-matrix"`,
/// scalars, and whitespace-separated lists such as `<imagelist>`).
pub fn parse_xml(text: &str, path: &Path) -> Result<Document, CalibError> {
    let doc = roxmltree::Document::parse(text)
        .map_err(|e| file_err(path, "<document>", format!("well-formed XML: {e}")))?;
    let root = doc.root_element();
    if root.tag_name().name() != "opencv_storage" {
        return Err(file_err(path, "<document>", "an <opencv_storage> root"));
    }
    let mut nodes = BTreeMap::new();
    for el in root.children().filter(|n| n.is_element()) {
        let key = el.tag_name().name().to_string();
        if el.attribute("type_id") == Some("opencv-matrix") {
            let child = |name: &str| {
                el.children()
                    .find(|c| c.tag_name().name() == name)
                    .and_then(|c| c.text())
                    .ok_or_else(|| file_err(path, &format!("{key}.{name}"), "present"))
            };
            let rows: usize = child("rows")?
                .trim()
                .parse()
                .map_err(|_| file_err(path, &format!("{key}.rows"), "an integer"))?;
            let cols: usize = child("cols")?
                .trim()
                .parse()
                .map_err(|_| file_err(path, &format!("{key}.cols"), "an integer"))?;
            let vals: Result<Vec<f64>, _> =
                child("data")?.split_whitespace().map(str::parse).collect();
            let vals = vals.map_err(|_| file_err(path, &format!("{key}.data"), "numbers"))?;
            if vals.len() != rows * cols {
                return Err(file_err(
                    path,
                    &format!("{key}.data"),
                    format!("{} values", rows * cols),
                ));
            }
            nodes.insert(
                key,
                Node::Matrix(DMatrix::from_row_slice(rows, cols, &vals)),
            );
        } else {
            let text = el.text().unwrap_or("").trim();
            let items: Vec<String> = text
                .split_whitespace()
                .map(|s| s.trim_matches('"').to_string())
                .collect();
            let node = if items.len() == 1 {
                Node::Scalar(items[0].clone())
            } else {
                Node::List(items)
            };
            nodes.insert(key, node);
        }
    }
    Ok(Document {
        path: path.to_path_buf(),
        nodes,
    })
}

/// Reads a FileStorage file (`.xml` → XML, otherwise YAML).
pub fn read_document(path: impl AsRef<Path>) -> Result<Document, CalibError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("xml"))
        || text.trim_start().starts_with("<?xml")
    {
        parse_xml(&text, path)
    } else {
        parse_yaml(&text, path)
    }
}

/// A calibrated stereo rig, as stored in `rig.yaml` (DESIGN.md §3).
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    /// Left camera (the reference).
    pub left: Camera,
    /// Right camera.
    pub right: Camera,
    /// OpenCV's R, T.
    pub right_from_left: Pose,
    /// Essential matrix.
    pub essential: Matrix3<f64>,
    /// Fundamental matrix.
    pub fundamental: Matrix3<f64>,
    /// Rectification (R1 R2 P1 P2 Q), when computed.
    pub rectification: Option<Rectification>,
    /// Image size of both cameras.
    pub image_size: Size,
}

fn write_matrix(out: &mut String, name: &str, rows: usize, cols: usize, data: &[f64]) {
    let _ = writeln!(
        out,
        "{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d"
    );
    let vals: Vec<String> = data.iter().map(|v| format!("{v:.17e}")).collect();
    let _ = writeln!(out, "   data: [ {} ]", vals.join(", "));
}

fn row_major<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}

fn model_name(m: DistortionModel) -> &'static str {
    match m {
        DistortionModel::None => "none",
        DistortionModel::BrownConrady => "brown_conrady",
        DistortionModel::Rational => "rational",
        DistortionModel::KannalaBrandt => "kannala_brandt",
    }
}

/// Serialises a rig as OpenCV FileStorage YAML (readable by `cv2.FileStorage`).
pub fn rig_to_yaml(rig: &Rig) -> String {
    let mut s = String::from("%YAML:1.0\n---\n");
    let _ = writeln!(
        s,
        "image_width: {}\nimage_height: {}",
        rig.image_size.width, rig.image_size.height
    );
    let _ = writeln!(
        s,
        "distortion_model_1: \"{}\"\ndistortion_model_2: \"{}\"",
        model_name(rig.left.model),
        model_name(rig.right.model)
    );
    write_matrix(&mut s, "K1", 3, 3, &row_major(&rig.left.k()));
    let d1 = rig.left.distortion();
    write_matrix(
        &mut s,
        "D1",
        1,
        d1.len().max(1),
        if d1.is_empty() { &[0.0] } else { d1 },
    );
    write_matrix(&mut s, "K2", 3, 3, &row_major(&rig.right.k()));
    let d2 = rig.right.distortion();
    write_matrix(
        &mut s,
        "D2",
        1,
        d2.len().max(1),
        if d2.is_empty() { &[0.0] } else { d2 },
    );
    write_matrix(&mut s, "R", 3, 3, &row_major(&rig.right_from_left.rotation));
    write_matrix(
        &mut s,
        "T",
        3,
        1,
        rig.right_from_left.translation.as_slice(),
    );
    write_matrix(&mut s, "E", 3, 3, &row_major(&rig.essential));
    write_matrix(&mut s, "F", 3, 3, &row_major(&rig.fundamental));
    if let Some(r) = &rig.rectification {
        write_matrix(&mut s, "R1", 3, 3, &row_major(&r.r1));
        write_matrix(&mut s, "R2", 3, 3, &row_major(&r.r2));
        write_matrix(&mut s, "P1", 3, 4, &row_major(&r.p1));
        write_matrix(&mut s, "P2", 3, 4, &row_major(&r.p2));
        write_matrix(&mut s, "Q", 4, 4, &row_major(&r.q));
        let roi = |x: Rect| [x.x as f64, x.y as f64, x.width as f64, x.height as f64];
        write_matrix(&mut s, "roi1", 1, 4, &roi(r.roi1));
        write_matrix(&mut s, "roi2", 1, 4, &roi(r.roi2));
        let _ = writeln!(s, "vertical: {}", i32::from(r.vertical));
    }
    s
}

/// Writes `rig.yaml`.
pub fn write_rig(path: impl AsRef<Path>, rig: &Rig) -> Result<(), CalibError> {
    let path = path.as_ref();
    std::fs::write(path, rig_to_yaml(rig)).map_err(|source| CalibError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn model_from(doc: &Document, key: &str, n: usize) -> Result<DistortionModel, CalibError> {
    if doc.nodes.contains_key(key) {
        return match doc.string(key)?.as_str() {
            "none" => Ok(DistortionModel::None),
            "brown_conrady" | "plumb_bob" => Ok(DistortionModel::BrownConrady),
            "rational" | "rational_polynomial" => Ok(DistortionModel::Rational),
            "kannala_brandt" | "equidistant" | "fisheye" => Ok(DistortionModel::KannalaBrandt),
            other => Err(file_err(
                &doc.path,
                key,
                format!("a distortion model name, found `{other}`"),
            )),
        };
    }
    // OpenCV files carry no model name: infer from the coefficient count.
    match n {
        0 => Ok(DistortionModel::None),
        4 | 5 => Ok(DistortionModel::BrownConrady),
        8 | 12 | 14 => Ok(DistortionModel::Rational),
        _ => Err(file_err(
            &doc.path,
            key,
            format!("4, 5, 8, 12 or 14 distortion coefficients, found {n}"),
        )),
    }
}

/// A camera from `K` and `D` nodes of a document.
pub fn camera_from(
    doc: &Document,
    k_key: &str,
    d_key: &str,
    model_key: &str,
) -> Result<Camera, CalibError> {
    let k = doc.matrix(k_key, 3, 3)?;
    let d = if doc.nodes.contains_key(d_key) {
        doc.vector(d_key)?
    } else {
        Vec::new()
    };
    let model = model_from(doc, model_key, d.len())?;
    let mut coeffs = vec![0.0; model.num_coeffs()];
    if d.len() > coeffs.len() && d[coeffs.len()..].iter().any(|v| *v != 0.0) {
        return Err(file_err(
            &doc.path,
            d_key,
            format!(
                "at most {} non-zero coefficients for this model",
                coeffs.len()
            ),
        ));
    }
    for (c, v) in coeffs.iter_mut().zip(&d) {
        *c = *v;
    }
    if model == DistortionModel::KannalaBrandt && d.len() != 4 {
        return Err(file_err(&doc.path, d_key, "4 fisheye coefficients"));
    }
    let cam = Camera::with_distortion(model, k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)], &coeffs)
        .map_err(|e| file_err(&doc.path, k_key, e.to_string()))?;
    cam.validate()
        .map_err(|e| file_err(&doc.path, k_key, e.to_string()))?;
    Ok(cam)
}

fn m3(m: &DMatrix<f64>) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[(i, j)])
}

/// Reads `rig.yaml` (or any FileStorage file with K1 D1 K2 D2 R T, e.g. OpenCV's
/// `stereo_calib` outputs); E, F and the rectification are optional.
pub fn read_rig(path: impl AsRef<Path>) -> Result<Rig, CalibError> {
    let doc = read_document(path)?;
    let left = camera_from(&doc, "K1", "D1", "distortion_model_1")?;
    let right = camera_from(&doc, "K2", "D2", "distortion_model_2")?;
    let r = m3(&doc.matrix("R", 3, 3)?);
    if (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-6 {
        return Err(file_err(&doc.path, "R", "a rotation matrix (orthonormal)"));
    }
    let t = doc.vector("T")?;
    if t.len() != 3 {
        return Err(file_err(&doc.path, "T", "3 values"));
    }
    let right_from_left = Pose::new(r, Vector3::new(t[0], t[1], t[2]));
    let (e0, f0) = crate::stereo::essential_fundamental(&left, &right, &right_from_left);
    let essential = if doc.nodes.contains_key("E") {
        m3(&doc.matrix("E", 3, 3)?)
    } else {
        e0
    };
    let fundamental = if doc.nodes.contains_key("F") {
        m3(&doc.matrix("F", 3, 3)?)
    } else {
        f0
    };
    let w = doc.number("image_width")?;
    let h = doc.number("image_height")?;
    if !(w >= 1.0 && h >= 1.0 && w.fract() == 0.0 && h.fract() == 0.0) {
        return Err(file_err(
            &doc.path,
            "image_width/image_height",
            "positive integers",
        ));
    }
    let image_size = Size::new(w as usize, h as usize);
    let rectification = if doc.nodes.contains_key("P1") {
        let p = |k: &str| -> Result<Matrix3x4<f64>, CalibError> {
            let m = doc.matrix(k, 3, 4)?;
            Ok(Matrix3x4::from_fn(|i, j| m[(i, j)]))
        };
        let q = doc.matrix("Q", 4, 4)?;
        let roi = |k: &str| -> Result<Rect, CalibError> {
            if !doc.nodes.contains_key(k) {
                return Ok(Rect::of_size(image_size));
            }
            let v = doc.vector(k)?;
            if v.len() != 4 || v.iter().any(|x| *x < 0.0) {
                return Err(file_err(&doc.path, k, "4 non-negative values"));
            }
            Ok(Rect::new(
                v[0] as usize,
                v[1] as usize,
                v[2] as usize,
                v[3] as usize,
            ))
        };
        let vertical = doc.nodes.contains_key("vertical") && doc.number("vertical")? != 0.0;
        Some(Rectification {
            r1: m3(&doc.matrix("R1", 3, 3)?),
            r2: m3(&doc.matrix("R2", 3, 3)?),
            p1: p("P1")?,
            p2: p("P2")?,
            q: Matrix4::from_fn(|i, j| q[(i, j)]),
            roi1: roi("roi1")?,
            roi2: roi("roi2")?,
            vertical,
            size: image_size,
        })
    } else {
        None
    };
    Ok(Rig {
        left,
        right,
        right_from_left,
        essential,
        fundamental,
        rectification,
        image_size,
    })
}

/// One camera of a ROS `camera_info` file.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInfo {
    /// The camera name.
    pub name: String,
    /// Image size.
    pub size: Size,
    /// The camera.
    pub camera: Camera,
    /// Rectification rotation (identity for a mono camera).
    pub rectification: Matrix3<f64>,
    /// Projection matrix (3×4).
    pub projection: Matrix3x4<f64>,
}

fn ros_model(m: DistortionModel) -> &'static str {
    match m {
        DistortionModel::None | DistortionModel::BrownConrady => "plumb_bob",
        DistortionModel::Rational => "rational_polynomial",
        DistortionModel::KannalaBrandt => "equidistant",
    }
}

/// Serialises ROS `camera_info` YAML (as written by `camera_calibration`).
pub fn camera_info_to_yaml(ci: &CameraInfo) -> String {
    let mut s = String::new();
    let mat = |s: &mut String, name: &str, rows: usize, cols: usize, d: &[f64]| {
        let vals: Vec<String> = d.iter().map(|v| format!("{v:.17e}")).collect();
        let _ = writeln!(
            s,
            "{name}:\n  rows: {rows}\n  cols: {cols}\n  data: [{}]",
            vals.join(", ")
        );
    };
    let _ = writeln!(
        s,
        "image_width: {}\nimage_height: {}\ncamera_name: {}",
        ci.size.width, ci.size.height, ci.name
    );
    mat(&mut s, "camera_matrix", 3, 3, &row_major(&ci.camera.k()));
    let _ = writeln!(s, "distortion_model: {}", ros_model(ci.camera.model));
    let d: Vec<f64> = if ci.camera.model == DistortionModel::None {
        vec![0.0; 5]
    } else {
        ci.camera.distortion().to_vec()
    };
    mat(&mut s, "distortion_coefficients", 1, d.len(), &d);
    mat(
        &mut s,
        "rectification_matrix",
        3,
        3,
        &row_major(&ci.rectification),
    );
    mat(
        &mut s,
        "projection_matrix",
        3,
        4,
        &row_major(&ci.projection),
    );
    s
}

/// Parses ROS `camera_info` YAML.
pub fn parse_camera_info(text: &str, path: &Path) -> Result<CameraInfo, CalibError> {
    let doc = parse_yaml(text, path)?;
    let camera = camera_from(
        &doc,
        "camera_matrix",
        "distortion_coefficients",
        "distortion_model",
    )?;
    let w = doc.number("image_width")?;
    let h = doc.number("image_height")?;
    if !(w >= 1.0 && h >= 1.0) {
        return Err(file_err(
            path,
            "image_width/image_height",
            "positive integers",
        ));
    }
    let r = doc.matrix("rectification_matrix", 3, 3)?;
    let p = doc.matrix("projection_matrix", 3, 4)?;
    Ok(CameraInfo {
        name: doc.string("camera_name").unwrap_or_default(),
        size: Size::new(w as usize, h as usize),
        camera,
        rectification: m3(&r),
        projection: Matrix3x4::from_fn(|i, j| p[(i, j)]),
    })
}

/// Reads a ROS `camera_info` file.
pub fn read_camera_info(path: impl AsRef<Path>) -> Result<CameraInfo, CalibError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_camera_info(&text, path)
}

/// Writes a ROS `camera_info` file.
pub fn write_camera_info(path: impl AsRef<Path>, ci: &CameraInfo) -> Result<(), CalibError> {
    let path = path.as_ref();
    std::fs::write(path, camera_info_to_yaml(ci)).map_err(|source| CalibError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Serialises one camera as OpenCV FileStorage YAML (`camera_matrix`,
/// `distortion_coefficients`, as OpenCV's calibration sample writes).
pub fn camera_to_yaml(cam: &Camera, size: Size, rms_px: Option<f64>) -> String {
    let mut s = String::from("%YAML:1.0\n---\n");
    let _ = writeln!(
        s,
        "image_width: {}\nimage_height: {}",
        size.width, size.height
    );
    let _ = writeln!(s, "distortion_model: \"{}\"", model_name(cam.model));
    write_matrix(&mut s, "camera_matrix", 3, 3, &row_major(&cam.k()));
    let d = cam.distortion();
    write_matrix(
        &mut s,
        "distortion_coefficients",
        1,
        d.len().max(1),
        if d.is_empty() { &[0.0] } else { d },
    );
    if let Some(r) = rms_px {
        let _ = writeln!(s, "avg_reprojection_error: {r:.17e}");
    }
    s
}

/// Reads one camera from a FileStorage or ROS `camera_info` file: `camera_matrix` +
/// `distortion_coefficients` (OpenCV sample, ROS), else `K1`/`D1` (rig.yaml), else `M1`/`D1`
/// (OpenCV stereo sample). Returns the camera and, when the file has it, the image size.
pub fn read_camera(path: impl AsRef<Path>) -> Result<(Camera, Option<Size>), CalibError> {
    let doc = read_document(path)?;
    let cam = if doc.nodes.contains_key("camera_matrix") {
        camera_from(
            &doc,
            "camera_matrix",
            "distortion_coefficients",
            "distortion_model",
        )?
    } else if doc.nodes.contains_key("K1") {
        camera_from(&doc, "K1", "D1", "distortion_model_1")?
    } else if doc.nodes.contains_key("M1") {
        camera_from(&doc, "M1", "D1", "distortion_model_1")?
    } else {
        return Err(file_err(&doc.path, "camera_matrix", "present (or K1 / M1)"));
    };
    let size = match (doc.number("image_width"), doc.number("image_height")) {
        (Ok(w), Ok(h)) if w >= 1.0 && h >= 1.0 => Some(Size::new(w as usize, h as usize)),
        _ => None,
    };
    Ok((cam, size))
}
