//! Reading OpenCV cascade XML files: the current `opencv_storage` cascade format
//! (`<cascade type_id="opencv-cascade-classifier">`, written by `opencv_traincascade`) and the
//! older Haar format (`type_id="opencv-haar-classifier"`, written by `opencv_haartraining`),
//! which is converted on load into the same trees, as OpenCV 4's loader does.
//!
//! Every error names the element, as a slash-separated path from the cascade node with list
//! items written `_[i]`, e.g. `cascade/stages/_[3]/weakClassifiers/_[0]/leafValues`.

use std::path::Path;

use roxmltree::{Document, Node as XNode};
use stereotype_core::Size;

use super::model::{
    Cascade, Child, Features, HaarFeature, HaarRect, LbpFeature, Node, Split, Stage, WeakTree,
};
use crate::DetectError;

/// LBP codes are 8-bit, so categorical subsets have 256 bits.
const LBP_CATEGORIES: i64 = 256;
/// OpenCV's Haar features hold at most three rectangles (`HaarEvaluator::Feature::RECT_NUM`).
const MAX_HAAR_RECTS: usize = 3;

struct Ctx<'p> {
    path: &'p Path,
}

impl Ctx<'_> {
    fn err(&self, element: &str, expected: impl Into<String>) -> DetectError {
        DetectError::Malformed {
            path: self.path.to_path_buf(),
            element: element.to_string(),
            expected: expected.into(),
        }
    }

    fn child<'a, 'i>(
        &self,
        node: XNode<'a, 'i>,
        at: &str,
        name: &str,
    ) -> Result<XNode<'a, 'i>, DetectError> {
        elem_child(node, name).ok_or_else(|| self.err(&join(at, name), "element is missing"))
    }

    fn numbers(&self, node: XNode<'_, '_>, at: &str) -> Result<Vec<f64>, DetectError> {
        let text = node.text().unwrap_or("");
        text.split_ascii_whitespace()
            .map(|t| {
                t.parse::<f64>()
                    .map_err(|_| self.err(at, format!("a number, found {t:?}")))
            })
            .collect()
    }

    fn number(&self, node: XNode<'_, '_>, at: &str) -> Result<f64, DetectError> {
        let v = self.numbers(node, at)?;
        match v.as_slice() {
            [x] => Ok(*x),
            _ => Err(self.err(at, format!("one number, found {}", v.len()))),
        }
    }

    fn int(&self, node: XNode<'_, '_>, at: &str) -> Result<i64, DetectError> {
        let v = self.number(node, at)?;
        as_int(v).ok_or_else(|| self.err(at, format!("an integer, found {v}")))
    }

    fn text<'a>(&self, node: XNode<'a, '_>) -> &'a str {
        node.text().map(str::trim).unwrap_or("")
    }
}

fn as_int(v: f64) -> Option<i64> {
    (v.fract() == 0.0 && v.abs() < 9.0e15).then_some(v as i64)
}

fn join(at: &str, name: &str) -> String {
    if at.is_empty() {
        name.to_string()
    } else {
        format!("{at}/{name}")
    }
}

fn item(at: &str, i: usize) -> String {
    format!("{at}/_[{i}]")
}

fn elem_child<'a, 'i>(node: XNode<'a, 'i>, name: &str) -> Option<XNode<'a, 'i>> {
    node.children()
        .find(|c| c.is_element() && c.tag_name().name() == name)
}

fn elem_children<'a, 'i>(node: XNode<'a, 'i>) -> impl Iterator<Item = XNode<'a, 'i>> {
    node.children().filter(XNode::is_element)
}

/// Parses a cascade from the text of an XML file; `path` is only used in errors.
pub(crate) fn parse(text: &str, path: &Path) -> Result<Cascade, DetectError> {
    let doc = Document::parse(text).map_err(|e| xml_error(text, path, &e))?;
    let ctx = Ctx { path };
    let root = doc.root_element();
    if root.tag_name().name() != "opencv_storage" {
        return Err(ctx.err(
            root.tag_name().name(),
            "the root element <opencv_storage> of an OpenCV FileStorage file",
        ));
    }
    let top = elem_children(root)
        .next()
        .ok_or_else(|| ctx.err("opencv_storage", "a cascade element inside"))?;
    let name = top.tag_name().name().to_string();
    if elem_child(top, "stageType").is_some()
        || top.attribute("type_id") == Some("opencv-cascade-classifier")
    {
        parse_new(&ctx, top, &name)
    } else if elem_child(top, "size").is_some() && elem_child(top, "stages").is_some() {
        parse_old(&ctx, top, &name)
    } else {
        Err(ctx.err(
            &name,
            "a cascade: <stageType> (opencv_traincascade format) or <size> and <stages> (old Haar format)",
        ))
    }
}

fn parse_new(ctx: &Ctx<'_>, top: XNode<'_, '_>, at: &str) -> Result<Cascade, DetectError> {
    let st = ctx.child(top, at, "stageType")?;
    if ctx.text(st) != "BOOST" {
        return Err(ctx.err(
            &join(at, "stageType"),
            format!("BOOST, found {:?}", ctx.text(st)),
        ));
    }
    let ft_node = ctx.child(top, at, "featureType")?;
    let lbp = match ctx.text(ft_node) {
        "HAAR" => false,
        "LBP" => true,
        other => {
            return Err(ctx.err(
                &join(at, "featureType"),
                format!("HAAR or LBP, found {other:?}"),
            ));
        }
    };
    let window = window_size(ctx, top, at)?;
    let fp_at = join(at, "featureParams");
    let fp = ctx.child(top, at, "featureParams")?;
    let ncat_at = join(&fp_at, "maxCatCount");
    let ncat = ctx.int(ctx.child(fp, &fp_at, "maxCatCount")?, &ncat_at)?;
    let expected_ncat = if lbp { LBP_CATEGORIES } else { 0 };
    if ncat != expected_ncat {
        return Err(ctx.err(
            &ncat_at,
            format!(
                "{expected_ncat} for {} features, found {ncat}",
                if lbp { "LBP" } else { "HAAR" }
            ),
        ));
    }
    let node_step = if lbp { 3 + 8 } else { 4 };

    let stages_at = join(at, "stages");
    let stages_node = ctx.child(top, at, "stages")?;
    let mut stages = Vec::new();
    for (si, sn) in elem_children(stages_node).enumerate() {
        let s_at = item(&stages_at, si);
        let th_at = join(&s_at, "stageThreshold");
        let threshold = ctx.number(ctx.child(sn, &s_at, "stageThreshold")?, &th_at)? as f32;
        let wc_at = join(&s_at, "weakClassifiers");
        let wc = ctx.child(sn, &s_at, "weakClassifiers")?;
        let mut trees = Vec::new();
        for (wi, wn) in elem_children(wc).enumerate() {
            let w_at = item(&wc_at, wi);
            let in_at = join(&w_at, "internalNodes");
            let lv_at = join(&w_at, "leafValues");
            let raw = ctx.numbers(ctx.child(wn, &w_at, "internalNodes")?, &in_at)?;
            let leaves: Vec<f32> = ctx
                .numbers(ctx.child(wn, &w_at, "leafValues")?, &lv_at)?
                .into_iter()
                .map(|v| v as f32)
                .collect();
            if raw.is_empty() || raw.len() % node_step != 0 {
                return Err(ctx.err(
                    &in_at,
                    format!(
                        "a positive multiple of {node_step} numbers (left right feature {}), found {}",
                        if lbp { "subset[8]" } else { "threshold" },
                        raw.len()
                    ),
                ));
            }
            let nnodes = raw.len() / node_step;
            if leaves.len() != nnodes + 1 {
                return Err(ctx.err(
                    &lv_at,
                    format!(
                        "{} leaf values for {nnodes} nodes, found {}",
                        nnodes + 1,
                        leaves.len()
                    ),
                ));
            }
            let mut nodes = Vec::with_capacity(nnodes);
            for chunk in raw.chunks_exact(node_step) {
                let int = |v: f64| {
                    as_int(v).ok_or_else(|| ctx.err(&in_at, format!("an integer, found {v}")))
                };
                let left = child_of(ctx, int(chunk[0])?, nnodes, &in_at)?;
                let right = child_of(ctx, int(chunk[1])?, nnodes, &in_at)?;
                let feature = int(chunk[2])?;
                let feature = usize::try_from(feature).map_err(|_| {
                    ctx.err(&in_at, format!("a feature index ≥ 0, found {feature}"))
                })?;
                let split = if lbp {
                    let mut subset = [0u32; 8];
                    for (s, &v) in subset.iter_mut().zip(&chunk[3..]) {
                        let v = int(v)?;
                        // Subsets are stored as signed 32-bit words.
                        *s = i32::try_from(v).map_err(|_| {
                            ctx.err(&in_at, format!("a 32-bit subset word, found {v}"))
                        })? as u32;
                    }
                    Split::Categorical { subset }
                } else {
                    Split::Ordered {
                        threshold: chunk[3] as f32,
                    }
                };
                nodes.push(Node {
                    feature,
                    split,
                    left,
                    right,
                });
            }
            trees.push(WeakTree { nodes, leaves });
        }
        if trees.is_empty() {
            return Err(ctx.err(&wc_at, "at least one weak classifier"));
        }
        stages.push(Stage { threshold, trees });
    }
    if stages.is_empty() {
        return Err(ctx.err(&stages_at, "at least one stage"));
    }

    let f_at = join(at, "features");
    let fnode = ctx.child(top, at, "features")?;
    let features = if lbp {
        let mut out = Vec::new();
        for (i, n) in elem_children(fnode).enumerate() {
            let i_at = item(&f_at, i);
            let r_at = join(&i_at, "rect");
            let v = ctx.numbers(ctx.child(n, &i_at, "rect")?, &r_at)?;
            let v = ints(ctx, &v, 4, &r_at, "x y width height")?;
            let f = LbpFeature {
                x: v[0],
                y: v[1],
                width: v[2],
                height: v[3],
            };
            check_lbp(ctx, &f, window, &r_at)?;
            out.push(f);
        }
        Features::Lbp(out)
    } else {
        let mut out = Vec::new();
        for (i, n) in elem_children(fnode).enumerate() {
            let i_at = item(&f_at, i);
            out.push(haar_feature(ctx, n, &i_at, window)?);
        }
        Features::Haar(out)
    };
    check_feature_indices(ctx, &stages, features.len(), &stages_at)?;
    Ok(Cascade {
        window,
        features,
        stages,
    })
}

fn window_size(ctx: &Ctx<'_>, top: XNode<'_, '_>, at: &str) -> Result<Size, DetectError> {
    let mut dims = [0usize; 2];
    for (d, name) in dims.iter_mut().zip(["width", "height"]) {
        let n_at = join(at, name);
        let v = ctx.int(ctx.child(top, at, name)?, &n_at)?;
        *d = usize::try_from(v)
            .ok()
            .filter(|&v| (3..=4096).contains(&v))
            .ok_or_else(|| ctx.err(&n_at, format!("a window side in 3..=4096, found {v}")))?;
    }
    Ok(Size::new(dims[0], dims[1]))
}

fn child_of(ctx: &Ctx<'_>, v: i64, nnodes: usize, at: &str) -> Result<Child, DetectError> {
    if v > 0 {
        let i = v as usize;
        if i < nnodes {
            return Ok(Child::Node(i));
        }
    } else {
        let i = v.unsigned_abs() as usize;
        if i <= nnodes {
            return Ok(Child::Leaf(i));
        }
    }
    Err(ctx.err(
        at,
        format!(
            "a child index in -{nnodes}..={} (≤ 0 is a leaf), found {v}",
            nnodes - 1
        ),
    ))
}

fn ints(ctx: &Ctx<'_>, v: &[f64], n: usize, at: &str, what: &str) -> Result<Vec<i32>, DetectError> {
    if v.len() != n {
        return Err(ctx.err(at, format!("{n} numbers ({what}), found {}", v.len())));
    }
    v.iter()
        .map(|&x| {
            as_int(x)
                .and_then(|i| i32::try_from(i).ok())
                .ok_or_else(|| ctx.err(at, format!("an integer, found {x}")))
        })
        .collect()
}

fn haar_feature(
    ctx: &Ctx<'_>,
    n: XNode<'_, '_>,
    at: &str,
    window: Size,
) -> Result<HaarFeature, DetectError> {
    let rs_at = join(at, "rects");
    let rs = ctx.child(n, at, "rects")?;
    let tilted = match elem_child(n, "tilted") {
        Some(t) => ctx.int(t, &join(at, "tilted"))? != 0,
        None => false,
    };
    let mut rects = Vec::new();
    for (ri, r) in elem_children(rs).enumerate() {
        let r_at = item(&rs_at, ri);
        let v = ctx.numbers(r, &r_at)?;
        if v.len() != 5 {
            return Err(ctx.err(
                &r_at,
                format!("5 numbers (x y width height weight), found {}", v.len()),
            ));
        }
        let g = ints(ctx, &v[..4], 4, &r_at, "x y width height")?;
        let rect = HaarRect {
            x: g[0],
            y: g[1],
            width: g[2],
            height: g[3],
            weight: v[4] as f32,
        };
        check_haar_rect(ctx, &rect, tilted, window, &r_at)?;
        rects.push(rect);
    }
    if rects.is_empty() || rects.len() > MAX_HAAR_RECTS {
        return Err(ctx.err(
            &rs_at,
            format!("1 to {MAX_HAAR_RECTS} rectangles, found {}", rects.len()),
        ));
    }
    Ok(HaarFeature { rects, tilted })
}

fn check_haar_rect(
    ctx: &Ctx<'_>,
    r: &HaarRect,
    tilted: bool,
    window: Size,
    at: &str,
) -> Result<(), DetectError> {
    let (ww, wh) = (window.width as i64, window.height as i64);
    let (x, y, w, h) = (
        i64::from(r.x),
        i64::from(r.y),
        i64::from(r.width),
        i64::from(r.height),
    );
    let ok = if tilted {
        // Corners (x, y), (x − h, y + h), (x + w, y + w), (x + w − h, y + w + h).
        w >= 0 && h >= 0 && y >= 0 && x - h >= 0 && x + w <= ww && y + w + h <= wh
    } else {
        w >= 0 && h >= 0 && x >= 0 && y >= 0 && x + w <= ww && y + h <= wh
    };
    if ok {
        Ok(())
    } else {
        Err(ctx.err(
            at,
            format!(
                "a {}rectangle inside the {}x{} window, found x={x} y={y} w={w} h={h}",
                if tilted { "tilted " } else { "" },
                ww,
                wh
            ),
        ))
    }
}

fn check_lbp(ctx: &Ctx<'_>, f: &LbpFeature, window: Size, at: &str) -> Result<(), DetectError> {
    let (x, y, w, h) = (
        i64::from(f.x),
        i64::from(f.y),
        i64::from(f.width),
        i64::from(f.height),
    );
    if w > 0
        && h > 0
        && x >= 0
        && y >= 0
        && x + 3 * w <= window.width as i64
        && y + 3 * h <= window.height as i64
    {
        Ok(())
    } else {
        Err(ctx.err(
            at,
            format!(
                "a 3x3 block grid inside the {} window, found x={x} y={y} block {w}x{h}",
                window
            ),
        ))
    }
}

fn check_feature_indices(
    ctx: &Ctx<'_>,
    stages: &[Stage],
    nfeatures: usize,
    stages_at: &str,
) -> Result<(), DetectError> {
    for (si, s) in stages.iter().enumerate() {
        for (wi, t) in s.trees.iter().enumerate() {
            for n in &t.nodes {
                if n.feature >= nfeatures {
                    return Err(ctx.err(
                        &format!("{stages_at}/_[{si}]/weakClassifiers/_[{wi}]/internalNodes"),
                        format!(
                            "feature indices below {nfeatures} (the number of <features>), found {}",
                            n.feature
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The old `opencv-haar-classifier` format: each tree node holds its own feature, children
/// are `left_node`/`right_node` (node indices) or `left_val`/`right_val` (leaf values).
fn parse_old(ctx: &Ctx<'_>, top: XNode<'_, '_>, at: &str) -> Result<Cascade, DetectError> {
    let size_at = join(at, "size");
    let v = ctx.numbers(ctx.child(top, at, "size")?, &size_at)?;
    let v = ints(ctx, &v, 2, &size_at, "width height")?;
    let window = match (usize::try_from(v[0]), usize::try_from(v[1])) {
        (Ok(w), Ok(h)) if (3..=4096).contains(&w) && (3..=4096).contains(&h) => Size::new(w, h),
        _ => {
            return Err(ctx.err(
                &size_at,
                format!("window sides in 3..=4096, found {} {}", v[0], v[1]),
            ));
        }
    };
    let stages_at = join(at, "stages");
    let stages_node = ctx.child(top, at, "stages")?;
    let mut features = Vec::new();
    let mut stages = Vec::new();
    for (si, sn) in elem_children(stages_node).enumerate() {
        let s_at = item(&stages_at, si);
        let th_at = join(&s_at, "stage_threshold");
        let threshold = ctx.number(ctx.child(sn, &s_at, "stage_threshold")?, &th_at)? as f32;
        let trees_at = join(&s_at, "trees");
        let trees_node = ctx.child(sn, &s_at, "trees")?;
        let mut trees = Vec::new();
        for (ti, tn) in elem_children(trees_node).enumerate() {
            let t_at = item(&trees_at, ti);
            let node_elems: Vec<_> = elem_children(tn).collect();
            let nnodes = node_elems.len();
            if nnodes == 0 {
                return Err(ctx.err(&t_at, "at least one tree node"));
            }
            let mut nodes = Vec::with_capacity(nnodes);
            let mut leaves = Vec::new();
            for (ni, nn) in node_elems.into_iter().enumerate() {
                let n_at = item(&t_at, ni);
                let feature = haar_feature(
                    ctx,
                    ctx.child(nn, &n_at, "feature")?,
                    &join(&n_at, "feature"),
                    window,
                )?;
                let thr_at = join(&n_at, "threshold");
                let threshold = ctx.number(ctx.child(nn, &n_at, "threshold")?, &thr_at)? as f32;
                let mut side =
                    |val: &str, node: &str| -> Result<Child, DetectError> {
                        if let Some(v) = elem_child(nn, val) {
                            let x = ctx.number(v, &join(&n_at, val))? as f32;
                            leaves.push(x);
                            Ok(Child::Leaf(leaves.len() - 1))
                        } else if let Some(c) = elem_child(nn, node) {
                            let c_at = join(&n_at, node);
                            let i = ctx.int(c, &c_at)?;
                            match usize::try_from(i) {
                                Ok(i) if i > 0 && i < nnodes => Ok(Child::Node(i)),
                                _ => Err(ctx
                                    .err(&c_at, format!("a node index in 1..{nnodes}, found {i}"))),
                            }
                        } else {
                            Err(ctx.err(&join(&n_at, val), format!("<{val}> or <{node}>")))
                        }
                    };
                let left = side("left_val", "left_node")?;
                let right = side("right_val", "right_node")?;
                nodes.push(Node {
                    feature: features.len(),
                    split: Split::Ordered { threshold },
                    left,
                    right,
                });
                features.push(feature);
            }
            if leaves.len() != nnodes + 1 {
                return Err(ctx.err(
                    &t_at,
                    format!(
                        "a binary tree with {} leaves for {nnodes} nodes, found {}",
                        nnodes + 1,
                        leaves.len()
                    ),
                ));
            }
            trees.push(WeakTree { nodes, leaves });
        }
        if trees.is_empty() {
            return Err(ctx.err(&trees_at, "at least one tree"));
        }
        stages.push(Stage { threshold, trees });
    }
    if stages.is_empty() {
        return Err(ctx.err(&stages_at, "at least one stage"));
    }
    Ok(Cascade {
        window,
        features: Features::Haar(features),
        stages,
    })
}

/// An XML syntax error, with the innermost element open at the error position, so a
/// truncated file names where it was cut.
fn xml_error(text: &str, path: &Path, e: &roxmltree::Error) -> DetectError {
    let pos = e.pos();
    let offset = offset_of(text, pos.row as usize, pos.col as usize);
    let mut open = open_elements(&text[..offset]);
    if open.is_empty() {
        // Errors about unclosed elements point back at the document start: a truncated
        // file is best described by what is still open at its end.
        open = open_elements(text);
    }
    DetectError::Xml {
        path: path.to_path_buf(),
        element: if open.is_empty() {
            "(document)".to_string()
        } else {
            open.join("/")
        },
        message: e.to_string(),
    }
}

/// Byte offset of a 1-based (row, column) position; columns count characters.
fn offset_of(text: &str, row: usize, col: usize) -> usize {
    let mut off = 0;
    for (i, line) in text.split_inclusive('\n').enumerate() {
        if i + 1 == row {
            let c = line
                .char_indices()
                .nth(col.saturating_sub(1))
                .map_or(line.len(), |(b, _)| b);
            return off + c;
        }
        off += line.len();
    }
    text.len()
}

/// Names of the elements still open at the end of `prefix` (a light tag scan that skips
/// comments, declarations and processing instructions).
fn open_elements(prefix: &str) -> Vec<String> {
    let mut stack: Vec<String> = Vec::new();
    let mut rest = prefix;
    while let Some(lt) = rest.find('<') {
        rest = &rest[lt..];
        if let Some(after) = rest.strip_prefix("<!--") {
            match after.find("-->") {
                Some(e) => rest = &after[e + 3..],
                None => break,
            }
            continue;
        }
        if rest.starts_with("<?") || rest.starts_with("<!") {
            match rest.find('>') {
                Some(e) => rest = &rest[e + 1..],
                None => break,
            }
            continue;
        }
        let Some(end) = rest.find('>') else {
            // A tag cut in the middle: name it as open.
            let name: String = rest[1..]
                .trim_start_matches('/')
                .chars()
                .take_while(|c| !c.is_whitespace())
                .collect();
            if !name.is_empty() && !rest.starts_with("</") {
                stack.push(name);
            }
            break;
        };
        let tag = &rest[1..end];
        if let Some(name) = tag.strip_prefix('/') {
            let name = name.trim();
            if let Some(p) = stack.iter().rposition(|s| s == name) {
                stack.truncate(p);
            }
        } else if !tag.ends_with('/') {
            let name: String = tag.chars().take_while(|c| !c.is_whitespace()).collect();
            stack.push(name);
        }
        rest = &rest[end + 1..];
    }
    stack
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_elements_tracks_nesting_and_skips_comments() {
        let s = "<?xml version=\"1.0\"?><!-- <x> --><a><b>1</b><c t=\"1\"><_><d/>";
        assert_eq!(open_elements(s), vec!["a", "c", "_"]);
        assert_eq!(open_elements("<a><b>1</b></a>"), Vec::<String>::new());
        assert_eq!(open_elements("<a><bc"), vec!["a", "bc"]);
    }

    #[test]
    fn offset_of_counts_rows_and_columns() {
        let s = "ab\ncdé\nf";
        assert_eq!(offset_of(s, 1, 1), 0);
        assert_eq!(offset_of(s, 2, 3), 5);
        assert_eq!(offset_of(s, 3, 1), 8);
        assert_eq!(offset_of(s, 9, 1), s.len());
    }
}
